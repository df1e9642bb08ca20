"""MSAA for geometry edges: the main pass shades once per pixel, a coverage pass finds which
surface each of N samples a pixel sees, and the resolve gives each sample the shade of the nearby
pixel that shows that surface, then filters the samples in scene-linear float (docs/antialiasing.md).

Why not the GL's own multisampled shading: a CPU rasterizer (llvmpipe) runs the fragment shader
for every 4x4 block a triangle touches in any sample, and the demo's spheres are a few pixels a
triangle, so multisampled shading cost 2x the 1x pass there. Here the costly shader runs exactly as
at 1x, and the coverage pass's shader writes one key: a normal and a depth.

- Coverage: N samples a pixel in multisampled R32F keys (``coverage.*``): the depth along the
  view axis with the normal in its lowest mantissa bits (shaders/include/common.glsl). Where the GL allows
  fewer than N but at least N/2, two passes of N/2, each with the camera shifted by a sixteenth of
  a pixel diagonally (``PASS_OFFSETS``): the two standard 4x patterns make an 8-rooks pattern.
- Matching (``shaders/resolve.frag``): among the 3x3 pixels around the sample's pixel, the one
  whose geometry target (Z, N) is nearest the sample's key, relative depth plus a quarter of
  1 - cos of the normals' angle; never background for a covered sample, nor a surface for an
  uncovered one; ties go to the centre nearest the sample. A pixel whose samples all see its own
  centre's surface is exactly its 1x value.
- Resolve: ``box``, each pixel the mean of its own samples; ``blackman-harris``, the samples of the
  pixel and its eight neighbours weighted by a radial Blackman-Harris window of radius
  ``BLACKMAN_HARRIS_RADIUS`` pixels at each sample's distance from the pixel centre.
- The geometry AOV target (N and Z) is never averaged: a pixel takes the shade of its front-most
  covered sample (least Z above 0; 0, the background, where none is covered).
"""
from __future__ import annotations

import ctypes
import math
from typing import Callable

import moderngl
import numpy as np

from ..errors import RenderError
from ..plan.antialiasing import MSAA_COUNTS
from .depth import MainDepth
from .entry_points import gl_function

BLACKMAN_HARRIS_RADIUS = 1.0  # pixels: a window two pixels wide, over the pixel's 3x3 neighbourhood
_BLACKMAN_HARRIS = (0.35875, 0.48829, 0.14128, 0.01168)
# Where the GL allows only N/2 samples: the camera's shift, in pixels, of each of the two passes.
PASS_OFFSETS = {1: ((0.0, 0.0),), 2: ((-1 / 16, -1 / 16), (1 / 16, 1 / 16))}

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


def coverage_passes(samples: int, most: int, limit_name: str, renderer: str) -> int:
    """How many coverage passes give ``samples`` where the GL allows ``most`` a pass: 1, or 2 of
    half as many; a RenderError naming the limit where even that is too many."""
    for passes in PASS_OFFSETS:
        if samples // passes <= most:
            return passes
    allowed = [n for n in MSAA_COUNTS if 1 < n <= 2 * most]
    raise RenderError(f"--msaa {samples} exceeds this GL's {limit_name} of {most} ({renderer})",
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


def shifted(view_projection: np.ndarray, offset: tuple[float, float], size: tuple[int, int]) -> np.ndarray:
    """``view_projection`` with the image moved by ``offset`` pixels (so that a sample at p sees
    what p - offset sees unshifted)."""
    shift = np.eye(4)
    shift[0, 3], shift[1, 3] = 2.0 * offset[0] / size[0], 2.0 * offset[1] / size[1]
    return shift @ view_projection


class Msaa:
    """The main pass's shaded targets (textures, read by the resolve), the coverage pass's
    multisampled keys, and the resolved targets the frame is read from."""

    def __init__(self, ctx: moderngl.Context, program_for: Callable[[str, dict], moderngl.Program],
                 size: tuple[int, int], samples: int, targets: int, filter_name: str, reversed_depth: bool,
                 renderer: str) -> None:
        """``program_for(name, defines)``: a registry program (shaders/coverage.*, resolve.*);
        ``targets``: the main pass's colour targets, the last of them its N/Z geometry target."""
        self.ctx, self.size, self.samples, self.filter = ctx, size, samples, filter_name
        most, limit_name = msaa_limit(ctx)
        self.offsets = PASS_OFFSETS[coverage_passes(samples, most, limit_name, renderer)]
        per_pass = samples // len(self.offsets)
        self.shaded = [ctx.texture(size, 4, dtype="f4") for _ in range(targets)]
        self.depth = MainDepth(ctx, size, reversed_depth, per_pass)  # the coverage passes'
        self.keys = [ctx.texture(size, 1, dtype="f4", samples=per_pass) for _ in self.offsets]
        self.coverage_fbos = [ctx.framebuffer(color_attachments=[k], depth_attachment=self.depth.renderbuffer)
                              for k in self.keys]
        self.resolved = [ctx.renderbuffer(size, 4, dtype="f4") for _ in range(targets)]
        self.marks = ctx.depth_renderbuffer(size)  # STAGE_MARK's: which pixels need the search
        self.resolved_fbo = ctx.framebuffer(color_attachments=self.resolved, depth_attachment=self.marks)
        self.flags = ctx.texture(size, 1, dtype="f1")
        self.flags_fbo = ctx.framebuffer(color_attachments=[self.flags])
        gl_positions = sample_positions(ctx, self.coverage_fbos[0], per_pass)
        self.positions = np.vstack([gl_positions - offset for offset in self.offsets])  # (samples, 2), 0..1
        box = filter_name == "box"
        weights = np.full((1, samples), 1.0 / samples) if box else resolve_weights(self.positions)
        units = {"u_shaded": np.arange(targets), "u_coverage": targets + np.arange(len(self.keys)),
                 "u_flags": np.array([targets + len(self.keys)])}
        values = {"u_weights": weights.astype(np.float32), "u_pixel_weights": weights.sum(axis=1).astype(np.float32),
                  "u_positions": (self.positions - 0.5).astype(np.float32)}
        values.update({name: unit.astype(np.int32) for name, unit in units.items()})
        self._stages: dict[str, tuple[moderngl.Program, moderngl.VertexArray]] = {}
        self._copies = [(ctx.framebuffer(color_attachments=[r]), ctx.framebuffer(color_attachments=[t]))
                        for r, t in zip(self.resolved, self.shaded)] if box else []
        for stage in ("CLASSIFY", "EDGE") if box else ("CLASSIFY", "MARK", "INTERIOR", "EDGE"):
            program = program_for("resolve", {"TARGETS": targets, "GEOMETRY_TARGET": targets - 1,
                                              "PASSES": len(self.offsets), "SAMPLES": per_pass,
                                              "RADIUS": 0 if box else 1, f"STAGE_{stage}": ""})
            for name, value in values.items():
                if name in program:  # each stage reads some of them
                    program[name].write(value.tobytes())
            self._stages[stage] = program, ctx.vertex_array(program, [])

    def draw_coverage(self, view_projection: np.ndarray, draw: Callable[[np.ndarray], None]) -> None:
        """The coverage passes: ``draw(clip_matrix)`` draws every visible instance with the coverage
        program (as the main pass draws them) for the camera shifted by each pass's offset."""
        for fbo, offset in zip(self.coverage_fbos, self.offsets):
            fbo.use()
            fbo.viewport = (0, 0, *self.size)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=self.depth.clear_value)
            with self.depth.state():
                draw(self.depth.clip_matrix(shifted(view_projection, offset, self.size)))

    def run(self) -> None:
        """Every target resolved into ``resolved_fbo``: the pixels classified and their
        neighbourhoods marked in the depth buffer, then the fixed filter (the box's: a copy) where
        no sample needs a search, and the search elsewhere (shaders/resolve.frag's stages)."""
        ctx = self.ctx
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        for unit, texture in enumerate(self.shaded + self.keys):
            texture.use(unit)
        masks = self.resolved_fbo.color_mask
        no_colour = tuple((False,) * 4 for _ in self.resolved)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"  # always: the mark is written everywhere
        if "MARK" in self._stages:
            ctx.disable(moderngl.DEPTH_TEST)
            self._fullscreen(self.flags_fbo, "CLASSIFY")
            self.flags.use(len(self.shaded) + len(self.keys))
            ctx.enable(moderngl.DEPTH_TEST)
            self.resolved_fbo.color_mask = no_colour
            self._fullscreen(self.resolved_fbo, "MARK")
        else:
            for target, source in self._copies:
                ctx.copy_framebuffer(target, source)
            self.resolved_fbo.color_mask = no_colour
            self._fullscreen(self.resolved_fbo, "CLASSIFY")
        self.resolved_fbo.color_mask = masks
        self.resolved_fbo.depth_mask = False
        for stage, test in (("INTERIOR", "<"), ("EDGE", ">")):  # the fullscreen triangle's depth is 0.5
            if stage in self._stages:
                ctx.depth_func = test
                self._fullscreen(self.resolved_fbo, stage)
        self.resolved_fbo.depth_mask = True
        ctx.depth_func = "<"
        ctx.disable(moderngl.DEPTH_TEST)

    def _fullscreen(self, fbo: moderngl.Framebuffer, stage: str) -> None:
        fbo.use()
        fbo.viewport = (0, 0, *self.size)
        self._stages[stage][1].render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for program, vao in self._stages.values():
            vao.release()
        for obj in (*self.coverage_fbos, *(fbo for pair in self._copies for fbo in pair), self.resolved_fbo, self.flags_fbo, self.flags, self.marks, *self.shaded,
                    *self.keys, *self.resolved, self.depth.renderbuffer):
            obj.release()
