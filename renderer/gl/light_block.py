"""Packs evaluated lights into the std140 ``LightBlock`` of shaders/include/lights.glsl.

Lights with a shadow map come first, in a fixed number of slots (the plan's shadowed lights, an
inert record where one is off this frame), then the lights without one. So the main pass knows at
compile time where each group starts: it shades the two groups in two loops, an unshadowed light
pays for no shadow lookup (a CPU rasterizer runs both sides of a branch), and the first lights of
each group get constant indices, which a CPU rasterizer reads once per draw instead of per pixel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..scene import DISK, DISTANT, DOME, RECT, Evaluated
from ..scene.radiometry import emission
from ..limits import MAX_LIGHTS

UNROLLED_LIGHTS = 4  # at most this many lights of each group get compile-time indices
FLOATS_PER_LIGHT = 24  # six vec4
HEADER_BYTES = 16
HARD_CONE_SCALE = 1e30


def block_size(max_lights: int = MAX_LIGHTS) -> int:
    """Bytes of the block: the header, ``max_lights`` records and one zero record after them."""
    return HEADER_BYTES + (max_lights + 1) * FLOATS_PER_LIGHT * 4


@dataclass(frozen=True)
class ShadowSlot:
    """Where a light's shadow lives this frame: first atlas tile, cube or single, AOV channel."""

    first_tile: int = -1
    cube: bool = False
    aov_channel: int = -1


NO_SHADOW = ShadowSlot()


def light_record(light: Evaluated, shadow: ShadowSlot = NO_SHADOW) -> np.ndarray:
    """The 24 floats of one light (see the struct in lights.glsl)."""
    m = np.asarray(light.transform, dtype=np.float64)
    axis = -m[:3, 2]
    axis = axis / max(np.linalg.norm(axis), 1e-300)
    if light.kind == DISTANT:
        axis = -axis  # distant lights store the direction towards the light
    emitted = emission(light).rgb
    cone = float(light.cone_angle)
    # The cone's smoothstep as clamp((cos - cos_outer) * scale): no division per pixel. No cone:
    # every cosine is inside; a hard edge: a scale so steep that it is a step at float precision.
    if cone < 90.0 and light.kind != DISTANT:
        outer = math.radians(max(cone, 0.0))
        cos_outer = math.cos(outer)
        cos_inner = math.cos(outer * (1.0 - min(max(float(light.cone_softness), 0.0), 1.0)))
        cone_scale = 1.0 / (cos_inner - cos_outer) if cos_inner - cos_outer > 1e-12 else HARD_CONE_SCALE
    else:
        cos_outer, cone_scale = -2.0, 1.0
    record = np.empty(FLOATS_PER_LIGHT, dtype=np.float64)
    # Homogeneous position: a point (w = 1), or for a distant light the unit direction towards it
    # (w = 0), so that one branch-free formula lights both (shaders/include/lights.glsl).
    record[0:4] = (*axis, 0.0) if light.kind == DISTANT else (*m[:3, 3], 1.0)
    record[4:8] = (*axis, cos_outer)
    record[8:12] = (*emitted, float(light.diffuse))
    # Focus exponent; Rect and Disk lights, one-sided cosine emitters, add one power of cos (to the axis).
    focus = 0.0 if light.kind == DISTANT else max(float(light.focus), 0.0)
    if light.kind in (RECT, DISK):
        focus += 1.0
    record[12:16] = (cone_scale, focus, float(light.specular), shadow.first_tile)
    record[16:20] = (*np.asarray(light.shadow.color, dtype=np.float64), float(light.shadow.falloff_gamma))
    record[20:24] = (float(shadow.cube), shadow.aov_channel, float(light.shadow.distance),
                     float(light.shadow.falloff))
    return record


def inert_record() -> np.ndarray:
    """A shadowed slot with no light this frame: no emission, a valid tile index, no AOV channel."""
    record = np.zeros(FLOATS_PER_LIGHT, dtype=np.float64)
    record[21] = -1.0
    return record


def pack(lights: Iterable[tuple[Evaluated, ShadowSlot]], shadowed_slots: int = 0,
         max_lights: int = MAX_LIGHTS) -> bytes:
    """std140 bytes of the block for (light, shadow slot) pairs; domes are not in the block.

    The header is (end of the lights in use, ``shadowed_slots``, 0, 0). Past the end the block is
    zeros: the main pass shades a few entries past it unguarded, and a zero record adds exactly 0."""
    pairs = [(light, slot) for light, slot in lights if light.kind != DOME]
    shadowed = [light_record(light, slot) for light, slot in pairs if slot.first_tile >= 0]
    unshadowed = [light_record(light, slot) for light, slot in pairs if slot.first_tile < 0]
    if len(shadowed) > shadowed_slots:
        raise ValueError(f"{len(shadowed)} shadowed lights exceed the block's {shadowed_slots} shadowed slots")
    end = shadowed_slots + len(unshadowed)
    if end > max_lights:
        raise ValueError(f"{end} lights exceed the light block's {max_lights}")
    records = shadowed + [inert_record()] * (shadowed_slots - len(shadowed)) + unshadowed
    header = np.array([end, shadowed_slots, 0, 0], dtype=np.int32).tobytes()
    body = np.zeros((max_lights + 1, FLOATS_PER_LIGHT), dtype=np.float32)
    if records:
        body[:end] = np.asarray(records, dtype=np.float32)
    return header + body.tobytes()
