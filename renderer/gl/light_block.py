"""Packs evaluated lights into the std140 ``LightBlock`` of shaders/include/lights.glsl.

Lights without a shadow map come first and the header says where the shadowed ones begin: a CPU
rasterizer runs both sides of a branch, so the main pass shades the two groups in two loops and
an unshadowed light does not pay for shadow lookups.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..scene import DISK, DISTANT, DOME, RECT, SPHERE, Evaluated
from ..scene.radiometry import emission

MAX_LIGHTS = 128
FLOATS_PER_LIGHT = 24  # six vec4
_KIND_CODE = {DISTANT: 0, SPHERE: 1, RECT: 2, DISK: 2}
HEADER_BYTES = 16


def block_size(max_lights: int = MAX_LIGHTS) -> int:
    return HEADER_BYTES + max_lights * FLOATS_PER_LIGHT * 4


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
    if cone < 90.0 and light.kind != DISTANT:
        outer = math.radians(max(cone, 0.0))
        cos_outer = math.cos(outer)
        cos_inner = math.cos(outer * (1.0 - min(max(float(light.cone_softness), 0.0), 1.0)))
    else:
        cos_outer, cos_inner = -2.0, -2.0
    record = np.empty(FLOATS_PER_LIGHT, dtype=np.float64)
    record[0:4] = (*m[:3, 3], _KIND_CODE[light.kind])
    record[4:8] = (*axis, cos_outer)
    record[8:12] = (*emitted, float(light.diffuse))
    record[12:16] = (cos_inner, max(float(light.focus), 0.0), float(light.specular), shadow.first_tile)
    record[16:20] = (*np.asarray(light.shadow.color, dtype=np.float64), float(light.shadow.falloff_gamma))
    record[20:24] = (float(shadow.cube), shadow.aov_channel, float(light.shadow.distance),
                     float(light.shadow.falloff))
    return record


def pack(lights: Iterable[tuple[Evaluated, ShadowSlot]], max_lights: int = MAX_LIGHTS) -> bytes:
    """std140 bytes of the block for (light, shadow slot) pairs; domes are not in the block."""
    pairs = [(light, slot) for light, slot in lights if light.kind != DOME]
    if len(pairs) > max_lights:
        raise ValueError(f"{len(pairs)} lights exceed the light block's {max_lights}")
    pairs.sort(key=lambda pair: pair[1].first_tile >= 0)  # stable: unshadowed, then shadowed
    unshadowed = sum(1 for _, slot in pairs if slot.first_tile < 0)
    header = np.array([len(pairs), unshadowed, 0, 0], dtype=np.int32).tobytes()
    body = np.zeros((max_lights, FLOATS_PER_LIGHT), dtype=np.float32)
    if pairs:
        body[:len(pairs)] = np.asarray([light_record(light, slot) for light, slot in pairs], dtype=np.float32)
    return header + body.tobytes()
