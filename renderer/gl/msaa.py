"""MSAA for geometry edges: the main pass draws into multisampled float targets and this resolves
them, in scene-linear float, into one value per pixel (docs/antialiasing.md).

The surface shader runs once per pixel and primitive, as GL runs it without sample shading (it
reads no gl_SampleID), so shadow lookups and lighting cost what they cost at 1x; only coverage
and depth are tested per sample. Two resolves of the beauty and the shadow AOV targets:

- ``box``: each pixel is the mean of its own samples (glBlitFramebuffer, ``ctx.copy_framebuffer``);
- ``blackman-harris``: a fullscreen pass reads the samples of the pixel and its eight neighbours
  (texelFetch on a sampler2DMS) and weights each by a radial Blackman-Harris window of radius
  ``BLACKMAN_HARRIS_RADIUS`` pixels at the sample's distance from the pixel centre. The positions
  are the GL's own (glGetMultisamplefv), so the weights follow whatever pattern the driver uses.

The geometry AOV target (N and Z) is never averaged: a pixel takes the front-most of its covered
samples (the least Z above 0; 0, the background, where none is covered).
"""
from __future__ import annotations

import ctypes
import math

import moderngl
import numpy as np

from ..errors import RenderError
from ..plan.antialiasing import MSAA_COUNTS
from .entry_points import gl_function

BLACKMAN_HARRIS_RADIUS = 1.0  # pixels: a window two pixels wide, over the pixel's 3x3 neighbourhood
_BLACKMAN_HARRIS = (0.35875, 0.48829, 0.14128, 0.01168)

GL_SAMPLE_POSITION = 0x8E50
GL_TEXTURE_2D_MULTISAMPLE = 0x9100
GL_RGBA32F = 0x8814
GL_SAMPLES = 0x80A9


def blackman_harris(r: np.ndarray | float, radius: float = BLACKMAN_HARRIS_RADIUS) -> np.ndarray:
    """The radial 4-term Blackman-Harris window at distance ``r`` (pixels): 1 at 0, 0 from ``radius`` on."""
    x = np.minimum(np.abs(np.asarray(r, dtype=np.float64)) / radius, 1.0)
    a0, a1, a2, a3 = _BLACKMAN_HARRIS
    w = a0 + a1 * np.cos(math.pi * x) + a2 * np.cos(2 * math.pi * x) + a3 * np.cos(3 * math.pi * x)
    return np.where(x < 1.0, w, 0.0) / sum(_BLACKMAN_HARRIS)


def resolve_weights(positions: np.ndarray) -> np.ndarray:
    """(9, samples) weights, summing to 1, of the samples of the 3x3 neighbourhood (rows dy, then
    dx, from -1) for ``positions`` (samples, 2) in 0..1 within a pixel."""
    offsets = np.array([(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1)], dtype=np.float64)
    where = offsets[:, None, :] + positions[None, :, :] - 0.5  # relative to the pixel centre
    weights = blackman_harris(np.linalg.norm(where, axis=2))
    return weights / weights.sum()


def msaa_limit(ctx: moderngl.Context) -> tuple[int, str]:
    """The most samples this GL gives float colour textures and depth: (count, what sets it)."""
    limits = {name: int(ctx.info.get(name) or 0) for name in
              ("GL_MAX_SAMPLES", "GL_MAX_COLOR_TEXTURE_SAMPLES", "GL_MAX_DEPTH_TEXTURE_SAMPLES")}
    query = gl_function("glGetInternalformativ", ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_int,
                        ctypes.POINTER(ctypes.c_int))
    if query is not None:  # GL 4.2: what RGBA32F itself allows, which may be below GL_MAX_SAMPLES
        counts = (ctypes.c_int * 8)()
        query(GL_TEXTURE_2D_MULTISAMPLE, GL_RGBA32F, GL_SAMPLES, 8, counts)
        if counts[0] > 0:
            limits["GL_SAMPLES of RGBA32F"] = max(counts)
    name = min(limits, key=lambda k: limits[k])
    return limits[name], name


def check_msaa(ctx: moderngl.Context, samples: int, renderer: str) -> None:
    """A RenderError naming the limit when this GL cannot multisample float targets ``samples`` times."""
    most, name = msaa_limit(ctx)
    if samples > most:
        allowed = [n for n in MSAA_COUNTS if 1 < n <= most]
        raise RenderError(f"--msaa {samples} exceeds this GL's {name} of {most} ({renderer})",
                          hint=f"use --msaa {allowed[-1]}" if allowed else "leave --msaa out (or use --supersample)")


def sample_positions(ctx: moderngl.Context, fbo: moderngl.Framebuffer, samples: int) -> np.ndarray:
    """(samples, 2) positions within the pixel (0..1, from the lower left) as the GL reports them
    for ``fbo``; the standard pattern of that count where glGetMultisamplefv is missing."""
    query = gl_function("glGetMultisamplefv", ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_float))
    if query is None:
        return STANDARD_POSITIONS[samples]
    fbo.use()
    out = np.zeros((samples, 2))
    for i in range(samples):
        value = (ctypes.c_float * 2)()
        query(GL_SAMPLE_POSITION, i, value)
        out[i] = value[0], value[1]
    return out


# The D3D/Vulkan standard patterns (what llvmpipe uses, and most GPUs), in sixteenths of a pixel.
STANDARD_POSITIONS = {
    4: np.array([(6, 2), (14, 6), (2, 10), (10, 14)]) / 16.0,
    8: np.array([(9, 5), (7, 11), (13, 9), (5, 3), (3, 13), (1, 7), (11, 15), (15, 1)]) / 16.0,
}


class Resolve:
    """Multisampled colour targets of the main pass and their resolve into single-sample ones."""

    def __init__(self, ctx: moderngl.Context, program_for, size: tuple[int, int], samples: int, targets: int,
                 geometry_target: int | None, filter_name: str, depth: moderngl.Renderbuffer) -> None:
        """``program_for(defines)``: the resolve program (shaders/resolve.*) with those defines;
        ``geometry_target``: the index of the N/Z target, resolved front-most, or None."""
        self.ctx, self.size, self.samples, self.filter = ctx, size, samples, filter_name
        self.geometry_target = geometry_target
        self.multisampled = [ctx.texture(size, 4, dtype="f4", samples=samples) for _ in range(targets)]
        self.fbo = ctx.framebuffer(color_attachments=self.multisampled, depth_attachment=depth)
        self.resolved = [ctx.renderbuffer(size, 4, dtype="f4") for _ in range(targets)]
        self.resolved_fbo = ctx.framebuffer(color_attachments=self.resolved)
        self._sources = [ctx.framebuffer(color_attachments=[t]) for t in self.multisampled]
        self._targets = [ctx.framebuffer(color_attachments=[t]) for t in self.resolved]
        self.positions = sample_positions(ctx, self.fbo, samples)
        defines = {"SAMPLES": samples}
        self._filter = program_for({**defines, "RESOLVE_BLACKMAN_HARRIS": ""})
        self._filter["u_weights"].write(resolve_weights(self.positions).astype(np.float32).tobytes())
        self._nearest = program_for({**defines, "RESOLVE_NEAREST": ""})
        self._vao = ctx.vertex_array(self._filter, [])
        self._nearest_vao = ctx.vertex_array(self._nearest, [])

    def run(self) -> None:
        """Every target resolved: box by a blit, Blackman-Harris and the geometry AOV by a fullscreen pass."""
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        for index, (source, target) in enumerate(zip(self._sources, self._targets)):
            if index == self.geometry_target:
                self._draw(self._nearest, self._nearest_vao, index, target)
            elif self.filter == "box":
                self.ctx.copy_framebuffer(target, source)
            else:
                self._draw(self._filter, self._vao, index, target)

    def _draw(self, program: moderngl.Program, vao: moderngl.VertexArray, index: int,
              target: moderngl.Framebuffer) -> None:
        target.use()
        target.viewport = (0, 0, *self.size)
        self.multisampled[index].use(0)
        program["u_samples"].value = 0
        vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for obj in (self._vao, self._nearest_vao, *self._sources, *self._targets, self.fbo, self.resolved_fbo,
                    *self.multisampled, *self.resolved):
            obj.release()

