"""Every hard limit Luces enforces, in one table: checked at load (scene files), at parse
(command line) and stated the same in the JSON schemas and docs/reliability.md.

A limit exists where the GPU layout, float32 or memory would otherwise fail later and less
clearly; each row says why.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limit:
    name: str
    value: float
    what: str
    why: str


LIMITS: tuple[Limit, ...] = (
    Limit("lights", 128, "lights in one scene, dome lights included", "the light block is a fixed std140 array"),
    Limit("resolution", 16384, "image width or height in pixels, supersampling included", "GL framebuffer size"),
    Limit("mesh_light_emitters", 8, "rect emitters one MeshLightAPI prim becomes (more flat facets are merged)",
          "each is a light-block slot and a shadow map"),
    Limit("shadow_resolution", 8192, "shadow-map size per light", "the shadow atlas texture size"),
    Limit("shadow_tiles", 256, "shadow tiles per frame (a cube map is 6)", "the atlas' tile table"),
    Limit("frames", 1_000_000, "frames in one frame spec or one scene's time range", "a typo like 1:1e9"),
    Limit("json_bytes", 64 * 1024 * 1024, "size of one JSON scene or job file", "bigger scenes belong in USD"),
    Limit("json_items", 1_000_000, "items in one inline JSON array", "memory while validating"),
    Limit("json_depth", 64, "nesting depth of a JSON document", "Python's recursion limit while validating"),
    Limit("sh_order", 4, "spherical-harmonics order of a dome (25 coefficients)", "the SH block size"),
    Limit("float32", 3.4e38, "any value after unit conversion and radiometry", "GPU data is 32-bit float"),
)

_BY_NAME = {limit.name: limit for limit in LIMITS}


def limit(name: str) -> float:
    """The value of one row of ``LIMITS``."""
    return _BY_NAME[name].value


MAX_LIGHTS = int(limit("lights"))
MAX_RESOLUTION = int(limit("resolution"))
MAX_MESH_LIGHT_EMITTERS = int(limit("mesh_light_emitters"))
MAX_SHADOW_RESOLUTION = int(limit("shadow_resolution"))
MAX_SHADOW_TILES = int(limit("shadow_tiles"))
MAX_FRAMES = int(limit("frames"))
MAX_FILE_BYTES = int(limit("json_bytes"))
MAX_INLINE_ITEMS = int(limit("json_items"))
MAX_JSON_DEPTH = int(limit("json_depth"))
MAX_SH_ORDER = int(limit("sh_order"))
FLOAT32_MAX = limit("float32")
