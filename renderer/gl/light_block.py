"""Packs the frame's light states into the std140 ``LightBlock`` (declared in renderer/blocks.py).

Lights with a shadow map come first, in a fixed number of slots (the plan's shadowed lights, an
inert record where one is off this frame), then the lights without one. So the main pass knows at
compile time where each group starts: it shades the two groups in two loops, an unshadowed light
pays for no shadow lookup (a CPU rasterizer runs both sides of a branch), and the first lights of
each group get constant indices, which a CPU rasterizer reads once per draw instead of per pixel.
The first shadowed slots also have a filter compiled in (the plan's ``shadow_slot_filters``): each
holds a light drawn with that filter, or an inert record, never another light.
Records are written by the declaration's field names; emission comes resolved in the LightState.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..limits import MAX_LIGHTS
from ..scene import CYLINDER, DISK, DISTANT, DOME, RECT, SPHERE, in_collection
from ..scene.frame import LightState
from ..scene.radiometry import shaded_as_area
from ..blocks import LIGHT_BLOCK

HARD_CONE_SCALE = 1e30
# The shape codes of shaders/include/area_lights.glsl (AREA_RECT ...); 0: shaded as a point.
AREA_SHAPES = {RECT: 1, DISK: 2, SPHERE: 3, CYLINDER: 4}


def block_size(max_lights: int = MAX_LIGHTS) -> int:
    """Bytes of the block: the header, ``max_lights`` records and one zero record after them."""
    return LIGHT_BLOCK.dtype(MAX_LIGHTS=max_lights).itemsize


@dataclass(frozen=True)
class ShadowSlot:
    """Where a light's shadow lives this frame: first atlas tile, cube or single, AOV channel."""

    first_tile: int = -1
    cube: bool = False
    aov_channel: int = -1
    filter_code: int = -1  # the shadow filter's code (renderer/gl/shadows.py, filter_code)


NO_SHADOW = ShadowSlot()
RECORD = LIGHT_BLOCK.dtype(MAX_LIGHTS=MAX_LIGHTS)["lights"].base  # one Light struct


def light_record(light: LightState, shadow: ShadowSlot = NO_SHADOW) -> np.ndarray:
    """One light's ``Light`` struct (renderer/blocks.py), a 0-d record filled by field name.

    The values are worked out in float64 and rounded once, when stored. A light without a shadow
    state keeps zero shadow colour, distance and falloff: it is in the unshadowed group, which
    never reads them."""
    m = light.transform
    axis = -m[:3, 2]
    axis = axis / max(np.linalg.norm(axis), 1e-300)
    if light.kind == DISTANT:
        axis = -axis  # distant lights store the direction towards the light
    cone = light.cone_angle
    # The cone's smoothstep as clamp((cos - cos_outer) * scale): no division per pixel. No cone:
    # every cosine is inside; a hard edge: a scale so steep that it is a step at float precision.
    if cone < 90.0 and light.kind != DISTANT:
        outer = math.radians(max(cone, 0.0))
        cos_outer = math.cos(outer)
        cos_inner = math.cos(outer * (1.0 - min(max(light.cone_softness, 0.0), 1.0)))
        cone_scale = 1.0 / (cos_inner - cos_outer) if cos_inner - cos_outer > 1e-12 else HARD_CONE_SCALE
    else:
        cos_outer, cone_scale = -2.0, 1.0
    # Focus exponent, at the light's centre (area emitters: their own cosine is in the area integral).
    focus = 0.0 if light.kind == DISTANT else max(light.focus, 0.0)
    record = np.zeros((), RECORD)
    # Homogeneous position: a point (w = 1), or for a distant light the unit direction towards it
    # (w = 0), so that one branch-free formula lights both (shaders/include/lights.glsl).
    record["position"] = (*axis, 0.0) if light.kind == DISTANT else (*m[:3, 3], 1.0)
    record["axis_cos_outer"] = (*axis, cos_outer)
    record["color_diffuse"] = (*light.emission.rgb, light.diffuse)
    record["cone"] = (cone_scale, focus, light.specular, shadow.first_tile)
    s = light.shadow
    if s is not None:
        record["shadow_color"] = (*s.color, s.falloff_gamma)
    record["model"] = (float(light.light_model), 0.0, 0.0, 0.0)
    if shaded_as_area(light.kind, light.treat_as_point) and light.emission.projected_area > 0.0:
        record["area_u"], record["area_v"], record["area_scale"] = _area(light)
    record["shadow_info"] = (float(shadow.cube), shadow.aov_channel, s.distance if s else 0.0,
                             s.falloff if s else 0.0)
    return record


def _area(light: LightState) -> tuple[tuple, tuple, tuple]:
    """The area emitter's shape: its half extents along local X and Y in world space, its code and
    radius, and 1 / the projected area J refers to (renderer/scene/radiometry.py, positive here), so
    the shader gets the radiance as J / that area without a second colour. A zero-size emitter
    stays point-like."""
    m = light.transform[:3, :3]
    scale = np.linalg.norm(m, axis=0)
    half = {RECT: (light.width / 2.0, light.height / 2.0), DISK: (light.radius, light.radius),
            CYLINDER: (light.length / 2.0, 0.0), SPHERE: (0.0, 0.0)}[light.kind]
    radius = 0.0
    if light.kind == SPHERE:
        radius = light.radius * float(np.mean(scale))
    elif light.kind == CYLINDER:
        radius = light.radius * float(scale[1] + scale[2]) / 2.0
    return ((*(m[:, 0] * half[0]), float(AREA_SHAPES[light.kind])), (*(m[:, 1] * half[1]), radius),
            (1.0 / light.emission.projected_area, 0.0, 0.0, 0.0))


def inert_record() -> np.ndarray:
    """A shadowed slot with no light this frame: no emission, a valid tile index, no AOV channel."""
    record = np.zeros((), RECORD)
    record["shadow_info"][1] = -1.0
    return record


def slot_lights(lights: Iterable[tuple[LightState, ShadowSlot]], shadowed_slots: int = 0,
                max_lights: int = MAX_LIGHTS, slot_filters: tuple[int, ...] = ()
                ) -> list[tuple[LightState | None, ShadowSlot]]:
    """The block's slots in order: the shadowed lights, then the lights without a shadow map;
    domes are not in the block. The first ``len(slot_filters)`` slots each take the first shadowed
    light drawn with that filter code, or an inert (None) record; the other shadowed lights follow
    in order, and inert records pad the group to ``shadowed_slots`` at least. The main pass's
    light-linking mask numbers lights by these slots."""
    pairs = [(light, slot) for light, slot in lights if light.kind != DOME]
    rest = [(light, slot) for light, slot in pairs if slot.first_tile >= 0]
    unshadowed = [(light, slot) for light, slot in pairs if slot.first_tile < 0]
    shadowed: list[tuple[LightState | None, ShadowSlot]] = []
    for code in slot_filters:
        match = next((pair for pair in rest if pair[1].filter_code == code), None)
        shadowed.append(match or (None, NO_SHADOW))
        if match:
            rest.remove(match)
    shadowed += rest
    shadowed += [(None, NO_SHADOW)] * (shadowed_slots - len(shadowed))
    if len(shadowed) + len(unshadowed) > max_lights:
        raise ValueError(f"{len(shadowed) + len(unshadowed)} lights exceed the light block's {max_lights}")
    return shadowed + unshadowed


def pack(slots: list[tuple[LightState | None, ShadowSlot]], max_lights: int = MAX_LIGHTS) -> bytes:
    """std140 bytes of the block for ``slot_lights``' slots.

    The header is (end of the lights in use, the shadowed slots, 0, 0). Past the end the block is
    zeros: the main pass shades a few entries past it unguarded, and a zero record adds exactly 0."""
    block = LIGHT_BLOCK.zeros(MAX_LIGHTS=max_lights)
    shadowed = sum(1 for light, slot in slots if light is None or slot.first_tile >= 0)
    block["light_count"] = (len(slots), shadowed, 0, 0)
    if slots:
        block["lights"][:len(slots)] = [inert_record() if light is None else light_record(light, slot)
                                        for light, slot in slots]
    return block.tobytes()


def unlinked_mask(slots: list[tuple[LightState | None, ShadowSlot]], path: str) -> np.ndarray:
    """The light-linking mask of the instance at prim ``path``: bit ``i`` of the four uint32 is
    set when the light in slot ``i`` does not light it (its ``collection:lightLink`` leaves it out)."""
    mask = np.zeros(4, dtype=np.uint32)
    for i, (light, _) in enumerate(slots):
        if light is not None and not in_collection(light.light_link, path):
            mask[i >> 5] |= np.uint32(1 << (i & 31))
    return mask
