"""Shadow maps: one depth atlas holding every shadowed light's tiles, and the depth-only pass.

A single depth texture (sampled through a compare sampler for PCF and a raw sampler for PCSS
blocker search) lets one main pass read all lights' shadows. Distant and spot lights take one
tile, point/rect/disk lights six cube-face tiles.
"""
from __future__ import annotations

import ctypes
from typing import Callable

import moderngl
import numpy as np

from ..errors import RenderError
from ..limits import MAX_SHADOW_TILES
from ..scene.frame import ShadowState
from ..shadows.frusta import ShadowView
from ..shadows.atlas import BYTES_PER_TEXEL, pack_tiles
from ..shadows.settings import FILTERS
from ..blocks import SHADOW_BLOCK
from .contact import ContactDepth
from .entry_points import gl_function

FILTER_USER = len(FILTERS)  # user shadow filter k has code FILTER_USER + k (shaders/include/shadows.glsl)


def filter_code(settings: ShadowState) -> int:
    """The shader's code for the filter a shadow is drawn with: a built-in's, or its user filter's."""
    return FILTER_USER + settings.user_filter if settings.user_filter >= 0 else FILTERS[settings.filter]


# The slope-scaled part of the caster offset is clamped to this many texels of depth
# (glPolygonOffsetClamp; for perspective maps at their near plane); the lookups' normal offset
# makes up for it at steep angles (shaders/include/shadows.glsl, docs/shadows.md "Bias").
SLOPE_CLAMP_TEXELS = 0.5


def polygon_offset_clamp(ctx: moderngl.Context) -> Callable[[float, float, float], None] | None:
    """glPolygonOffsetClamp (GL 4.6, ARB/EXT_polygon_offset_clamp), or None where the GL lacks it."""
    extensions = {"GL_ARB_polygon_offset_clamp", "GL_EXT_polygon_offset_clamp"}
    if ctx.version_code < 460 and not extensions & set(ctx.extensions):
        return None
    for symbol in ("glPolygonOffsetClamp", "glPolygonOffsetClampEXT"):
        function = gl_function(symbol, ctypes.c_float, ctypes.c_float, ctypes.c_float)
        if function is not None:
            return function
    return None


def slope_clamp_depth(view: ShadowView) -> float:
    """SLOPE_CLAMP_TEXELS texels of depth, in the tile's window depth (0..1).

    Orthographic depth is linear, so that is exact everywhere. Perspective depth is not: a metre at
    depth z spans f n / ((f - n) z^2) of it and a texel is texel_world z wide, so one window-depth
    clamp is SLOPE_CLAMP_TEXELS texels at the near plane and z / near times that farther out.
    """
    if view.orthographic:
        return SLOPE_CLAMP_TEXELS * view.texel_world / (view.far - view.near)
    return SLOPE_CLAMP_TEXELS * view.texel_world * view.far / (view.far - view.near)


class ShadowAtlas:
    """The depth texture, its two samplers, and the tile block uploaded each frame."""

    def __init__(self, ctx: moderngl.Context, sizes: list[int], slope_clamp: bool = True) -> None:
        if len(sizes) > MAX_SHADOW_TILES:
            raise RenderError(f"{len(sizes)} shadow tiles exceed the limit of {MAX_SHADOW_TILES}",
                              hint="turn shadows off (shadow:enable = false) on some point lights")
        self.ctx = ctx
        self.width, self.height, self.tiles = pack_tiles(sizes)
        limit = ctx.info["GL_MAX_TEXTURE_SIZE"]
        if self.width > limit:
            raise RenderError(f"shadow atlas {self.width}x{self.height} exceeds this GL's texture limit {limit}",
                              hint="lower luces:shadow:resolution or the shadow budget")
        self.texture = ctx.depth_texture((self.width, self.height))
        self.compare = ctx.sampler(texture=self.texture, filter=(moderngl.LINEAR, moderngl.LINEAR),
                                   compare_func="<=", repeat_x=False, repeat_y=False)
        self.raw = ctx.sampler(texture=self.texture, filter=(moderngl.NEAREST, moderngl.NEAREST),
                               compare_func="", repeat_x=False, repeat_y=False)
        self.fbo = ctx.framebuffer(depth_attachment=self.texture)
        self.records = SHADOW_BLOCK.zeros(MAX_SHADOW_TILES=MAX_SHADOW_TILES)
        self.block = ctx.buffer(reserve=self.records.nbytes)
        self.offset_clamp = polygon_offset_clamp(ctx) if slope_clamp else None
        self.view_plane = np.zeros(4)  # the camera's view depth as a plane: where cascades split
        self.contact: ContactDepth | None = None  # the contact-shadow depth, bound with the atlas

    @property
    def bytes(self) -> int:
        return self.width * self.height * BYTES_PER_TEXEL

    def set_tile(self, index: int, view: ShadowView, settings: ShadowState, soft_size: float,
                 first_texel: float | None = None) -> None:
        """Fill one tile's ``ShadowTile`` record (declared in renderer/blocks.py) by field name.

        ``first_texel``: a cascade's first cascade's texel; the PCF kernel is that many texels of
        the first cascade wide in every cascade (fewer taps of coarser texels, one at least), so
        the penumbra keeps its world size across splits. PCSS sizes its kernel from each tile's
        own texel and the light's size, so it does already; the normal offset stays in each
        cascade's texels, since that is what keeps its acne away (docs/cascades.md)."""
        tile, u, v = self.tiles[index], 1.0 / self.width, 1.0 / self.height
        rec = self.records["tiles"][index]
        rec["view_projection"] = view.view_projection.T  # GLSL's mat4 is stored column by column
        rec["rect"] = (tile.x * u, tile.y * v, tile.size * u, tile.size * v)
        code = filter_code(settings)
        taps = int(settings.kernel)
        if first_texel is not None and code != FILTERS["pcss"]:  # PCSS's disks follow each tile's texel already
            taps = max(1, round(taps * first_texel / view.texel_world))
        rec["filter_params"] = (code, taps, 0.0, float(settings.normal_offset))
        rec["projection"] = (view.near, view.far, 1.0 if view.orthographic else 0.0, view.texel_world)
        clamped = SLOPE_CLAMP_TEXELS if self.offset_clamp is not None else 0.0  # its floor for perspective maps
        rec["soft"] = (soft_size, view.extent, clamped, view.split)
        rec["contact"] = (float(settings.contact), view.reach, 0.0, 0.0)

    def render_tile(self, index: int, view: ShadowView, draw_casters, bias: float) -> None:
        """Depth-only pass of ``draw_casters(view_projection)`` into one tile."""
        tile = self.tiles[index]
        viewport = (tile.x, tile.y, tile.size, tile.size)
        self.fbo.use()
        self.fbo.viewport = viewport
        self.fbo.clear(depth=1.0, viewport=viewport)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)  # both faces cast: thin and open geometry shadows too
        factor, units = 1.5 * bias, 2.0 * bias
        self.ctx.polygon_offset = (factor, units)  # also enables GL_POLYGON_OFFSET_FILL
        if self.offset_clamp is not None:
            # A wall steep to the light would otherwise be pushed behind the floor it stands on,
            # which then compares as lit next to it (light leaking in at inside corners).
            self.offset_clamp(factor, units, slope_clamp_depth(view))
        draw_casters(view.view_projection)
        self.ctx.polygon_offset = (0.0, 0.0)  # glPolygonOffset also resets the clamp

    def upload(self) -> None:
        self.block.write(self.records.tobytes())

    def bind(self, program: moderngl.Program, block_binding: int, compare_unit: int, raw_unit: int) -> None:
        """The block and the atlas's samplers; the contact-shadow depth, where drawn, on ``raw_unit + 1``."""
        self.block.bind_to_uniform_block(block_binding)
        if self.contact is not None:
            self.contact.bind(program, raw_unit + 1)
        self.compare.use(compare_unit)
        self.raw.use(raw_unit)
        for name, value in (("u_shadow_compare", compare_unit), ("u_shadow_depth", raw_unit),
                            ("u_atlas_texel", (1.0 / self.width, 1.0 / self.height)),
                            ("u_view_plane", tuple(float(v) for v in self.view_plane))):
            if name in program:  # the GLSL compiler drops what a variant does not use
                program[name].value = value

    def release(self) -> None:
        for obj in (self.fbo, self.compare, self.raw, self.texture, self.block):
            obj.release()
