"""The main pass's shader variant: every switch the plan decides, typed, and the light and shadow
features a scene (or a light a script adds) needs compiled in."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..limits import MAX_LIGHTS, MAX_SHADOW_TILES
from ..scene import DISTANT, DOME, Light, ShadowSettings, Track
from ..scene.radiometry import shaded_as_area
from ..shadows.settings import MAX_SOFT_TEXELS, RenderFilter, drawn_filter


@dataclass(frozen=True)
class Variant:
    """The main pass's shader variant: every switch the plan decides, typed. ``defines()`` is its
    ``#define`` set, which the registry compiles (and keys its program cache by)."""

    shadowed_slots: int = 0  # fewest shadowed slots in the light block (the header says how many are used)
    unrolled_shadowed: int = 0  # shadowed lights with compile-time indices
    unrolled_lights: int = 0  # ... and unshadowed ones
    specular_phong: bool = False  # the built-in Phong surface model instead of Blinn-Phong (no define: a model file)
    light_area_shapes: tuple[str, ...] = ()  # area emitters' kinds, sorted (shaders/include/area_lights.glsl)
    light_cones: bool = False  # ShapingAPI cones
    light_focus: bool = False  # ShapingAPI focus
    light_ies: bool = False  # ShapingAPI IES profiles: their tables and each light's frame (shaders/include/ies.glsl)
    light_linking: bool = False  # collection:lightLink: a per-draw mask of the light slots not lit
    shadows: bool = False  # the shadow atlas, its lookups and the depth pass
    shadow_filters: tuple[str, ...] = ()  # the filters compiled in, sorted
    # the filter codes of the first shadowed slots, whose indices the compiler knows: their lights
    # run that filter's code only (shaders/include/shadows.glsl, slot_filter)
    shadow_slot_filters: tuple[int, ...] = ()
    shadow_pcf_kernel: int = 0  # widest PCF kernel (1: the single tap without a loop); 0: no PCF
    # PCSS's taps in straight-line code: every built-in PCSS light has kernel 1 and one lookup of
    # one map wherever it shines (a cube's faces, a distant light's single map), or the render is
    # supersampled (a quarter of the taps); see shaders/filters/pcss.glsl
    shadow_pcss_unrolled: bool = False
    # supersampled, each sample takes 1 / share of PCSS's taps (PCSS_SHARE); 0: all of them (1x, or no PCSS)
    shadow_pcss_share: int = 0
    shadow_receiver_plane: bool = False  # wide kernels follow the receiver's slope
    shadow_distance: bool = False  # UsdLux shadow:distance and falloff
    shadow_cascades: bool = False  # some distant light's shadow is split into cascades
    shadow_contact: bool = False  # some light marches contact shadows (a depth pre-pass)
    shadow_aov_targets: int = 0  # colour targets of four shadow AOV channels each
    sh_order: int | None = None  # SH lighting of this order; None: no SH code
    sh_per_vertex: bool = False  # SH evaluated per vertex
    sh_shadowed: bool = False  # per-vertex transfer vectors (renderer/lighting/sh_transfer.py)
    geometry_aov: bool = False  # one colour target of N and Z after the shadow ones
    vertex_color: bool = False  # per-vertex displayColor multiplies the diffuse colour
    textures: bool = False  # UsdUVTexture sampling, texture coordinates and tangents (renderer/plan/textures.py)
    # INSTANCED copies of the surface and depth programs for the instance groups (renderer/gl/geometry.py);
    # not in defines(): the copies draw beside the plain programs, each group's draws with its copy
    instanced: bool = False

    @property
    def color_targets(self) -> int:
        """Colour attachments of the main pass: beauty, the shadow AOVs, the geometry AOV."""
        return 1 + self.shadow_aov_targets + int(self.geometry_aov)

    def defines(self) -> dict[str, Any]:
        """The ``#define``s of shaders/surface.*: a name with "" for a switch, with a number for a count."""
        out: dict[str, Any] = {"MAX_LIGHTS": MAX_LIGHTS, "SHADOWED_SLOTS": self.shadowed_slots,
                               "UNROLLED_SHADOWED": self.unrolled_shadowed, "UNROLLED_LIGHTS": self.unrolled_lights}
        switches = {"LIGHT_AREA_SHAPES": bool(self.light_area_shapes),
                    **{f"AREA_{kind.upper()}_LIGHTS": True for kind in self.light_area_shapes},
                    "LIGHT_CONES": self.light_cones, "LIGHT_FOCUS": self.light_focus, "LIGHT_IES": self.light_ies,
                    "LIGHT_LINKING": self.light_linking, "SHADOWS": self.shadows,
                    "SHADOW_RECEIVER_PLANE": self.shadow_receiver_plane, "SHADOW_DISTANCE": self.shadow_distance,
                    "SHADOW_PCSS_UNROLLED": self.shadow_pcss_unrolled,
                    "SHADOW_CASCADES": self.shadow_cascades, "SHADOW_CONTACT": self.shadow_contact,
                    "SH_LIGHTING": self.sh_order is not None, "SH_PER_VERTEX": self.sh_per_vertex,
                    "SH_SHADOWED": self.sh_shadowed, "VERTEX_COLOR": self.vertex_color,
                    "TEXTURES": self.textures,
                    **{f"SHADOW_FILTER_{filt.upper()}": True for filt in self.shadow_filters}}
        out.update({name: "" for name, on in switches.items() if on})
        counts = {"MAX_SHADOW_TILES": MAX_SHADOW_TILES if self.shadows else 0,
                  "MAX_SOFT_TEXELS": MAX_SOFT_TEXELS if self.shadows else 0,
                  "SHADOW_PCF_KERNEL": self.shadow_pcf_kernel, "SHADOW_PCSS_SHARE": self.shadow_pcss_share,
                  "SHADOW_AOV_TARGETS": self.shadow_aov_targets,
                  "GEOMETRY_AOV_LOCATION": 1 + self.shadow_aov_targets if self.geometry_aov else 0}
        out.update({name: value for name, value in counts.items() if value})
        if self.shadow_slot_filters:
            out["SHADOW_SLOT_FILTERS"] = ",".join(str(code) for code in self.shadow_slot_filters)
        if self.sh_order is not None:
            out["SH_ORDER"] = self.sh_order
        return out


def light_features(lights: list[Light]) -> dict[str, Any]:
    """The Variant's light switches: cone, focus, IES, area-emitter (per shape) and linking code only
    for scenes with such lights."""
    features: dict[str, Any] = {}
    shapes = {light.kind for light in lights if shaded_as_area(light.kind, light.treat_as_point)}
    if shapes:
        features["light_area_shapes"] = tuple(sorted(shapes))
    for light in lights:
        if light.kind != DOME and light.kind != DISTANT and np.any(light.cone_angle.values < 90.0):
            features["light_cones"] = True
        if light.kind != DOME and np.any(light.focus.values > 0.0):
            features["light_focus"] = True
        if light.ies is not None:
            features["light_ies"] = True
        if light.kind != DOME and light.light_link is not None:
            features["light_linking"] = True
    return features


# Supersampled, each sample takes a quarter of PCSS's taps, 4 search and 8 compare: at 2 x 2 a pixel
# gets 1x's 48, and so few cost less as straight-line code than a loop does, in a spot's cone too.
# On the demo at 1280x720 --supersample 2 with its sphere lights' shadows PCSS: 1.3 to 1.4x the
# frame with PCF (half the taps in loops: 1.63x), the error 1.23 % against 1.61 % (docs/cascades.md).
PCSS_SHARE = 4


def shadow_features(shadows: list[ShadowSettings], filters: list[str], whole: list[bool],
                    supersample: int = 1) -> dict[str, Any]:
    """The Variant's shadow fields for these lights' shadow settings, each drawn with the filter in
    ``filters``; ``whole``: its map is looked up once wherever its light shines (a cube's six faces,
    a distant light's single map), not only in a spot's cone or a cascade's blend band. A pixel's
    ``supersample`` x ``supersample`` samples each turn their PCSS disks by their own angle, so
    they share its taps (PCSS_SHARE)."""
    pcf = [int(s.kernel) for s, filt in zip(shadows, filters) if filt == "pcf"]
    pcss = [(int(s.kernel), w) for s, filt, w in zip(shadows, filters, whole) if filt == "pcss"]
    return {"shadows": True, "shadow_filters": tuple(sorted(set(filters))),
            # the widest PCF kernel: 1 compiles the single tap without a loop
            "shadow_pcf_kernel": max(max(pcf), 1) if pcf else 0,
            # straight-line taps run at every pixel, where a loop skips the pixels a spot's cone or
            # a blend band leaves out, unless supersampling left so few (shaders/filters/pcss.glsl)
            "shadow_pcss_unrolled": bool(pcss) and all(k == 1 and (w or supersample > 1) for k, w in pcss),
            "shadow_pcss_share": PCSS_SHARE if pcss and supersample > 1 else 0,
            "shadow_receiver_plane": any(filt == "pcss" or (filt == "pcf" and s.kernel > 2)
                                         for s, filt in zip(shadows, filters)),
            "shadow_distance": any(np.any(s.distance.values > 0) for s in shadows)}


# What a script may add to any shadow when the render compiles every shadow filter in.
EVERY_SHADOW = ShadowSettings(distance=Track.constant(1.0), kernel=8)
_ALWAYS_DEFINED = frozenset(Variant().defines())  # the light block layout, in every variant


def missing_features(defines: dict[str, Any], light: Light, casts: bool, render: RenderFilter) -> list[str]:
    """The #defines ``light`` (and its shadow, if it ``casts``) needs that the compiled ``defines`` lack
    in ``render`` (the filter it sets for every shadow, its supersampling)."""
    filt = drawn_filter(light, render)
    shadow = shadow_features([light.shadow], [filt], [False], render.supersample) if casts else {}
    shadow["shadow_pcss_unrolled"] = False  # never needed: looped taps draw the same
    needs = Variant(**light_features([light]), **shadow)
    missing = [name for name in needs.defines() if name not in defines and name not in _ALWAYS_DEFINED]
    # a kernel past 1 needs loops, which a variant whose kernels are all 1 compiles without
    kernel = int(light.shadow.kernel)
    loopless = {"pcf": int(defines.get("SHADOW_PCF_KERNEL", 1)) == 1, "pcss": "SHADOW_PCSS_UNROLLED" in defines}
    if casts and kernel > 1 and loopless.get(filt, False) and f"SHADOW_FILTER_{filt.upper()}" not in missing:
        missing.append(f"{filt} loops for luces:shadow:kernel {kernel}")
    return missing
