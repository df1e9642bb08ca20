"""The three hook points a user shader can fill, each one GLSL function of a fixed signature.

One row per hook: what it is called in scene files, the function it must define, the signature
it must have, and what it binds to. docs/shaders.md is written from this table.
"""
from __future__ import annotations

from dataclasses import dataclass

SURFACE, LIGHT, SHADOW_FILTER = "surface", "light", "shadowFilter"


@dataclass(frozen=True)
class Hook:
    kind: str  # the name in scene files: luces:shader:<kind>, "shaders": {"<kind>": ...}
    function: str
    returns: str
    params: tuple[str, ...]  # parameter types, with their qualifiers, as GLSL writes them
    signature: str  # as docs and error messages show it
    binds_to: str  # "material" or "light"
    purpose: str

    def describe(self) -> str:
        return f"a {self.kind} shader defines {self.signature}"


HOOKS: dict[str, Hook] = {hook.kind: hook for hook in (
    Hook(SURFACE, "luces_shade", "vec3", ("Surface", "LightSample"),
         "vec3 luces_shade(Surface s, LightSample l)", "material",
         "the radiance the surface reflects towards the eye from one light; summed over the lights"),
    Hook(LIGHT, "luces_light", "vec3", ("int", "vec3", "out vec3"),
         "vec3 luces_light(int light, vec3 position, out vec3 to_light)", "light",
         "the irradiance at normal incidence the light sends to a point, and the unit direction to it"),
    Hook(SHADOW_FILTER, "luces_shadow_filter", "float", ("ShadowLookup",),
         "float luces_shadow_filter(ShadowLookup s)", "light",
         "the receiver's visibility in [0, 1] from the light's shadow tile"),
)}

# The built-in models and filters: shipped as contract files under shaders/.
BUILTIN_SURFACE_MODELS = {"blinn": "models/blinn_phong.glsl", "phong": "models/phong.glsl"}
BUILTIN_SHADOW_FILTERS = {"hard": "filters/hard.glsl", "pcf": "filters/pcf.glsl", "pcss": "filters/pcss.glsl"}
