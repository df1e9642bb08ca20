"""The frame state: the scene at one time code with the registry's overrides applied, evaluated once.

Every light is evaluated here and nowhere else in the frame: its tracks at ``t``, the script's
overrides layered over them (like a USD session layer over the animation), its emission resolved
by renderer/scene/radiometry.py and its shadow state. The shadow pass, the light-block packer and
the frame's error checks read these frozen records; nothing downstream re-evaluates a light.

``LightState.values`` is the evaluated light the records were made from: the plan's shadow views and
the SH dome projection read that form (light_block.light_record reads the records themselves).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import Evaluated, Light, Scene, evaluate
from .radiometry import Emission, emission


@dataclass(frozen=True)
class ShadowState:
    """A light's shadow at time t. ``enabled``: the script's switch and ``inputs:shadow:enable``."""

    enabled: bool
    resolution: int
    filter: str
    kernel: int
    bias: float
    normal_offset: float
    color: tuple[float, float, float]
    distance: float
    falloff: float
    falloff_gamma: float
    shadow_link: tuple[tuple[str, ...], tuple[str, ...], bool] | None


@dataclass(frozen=True)
class LightState:
    """One light at time t, as every pass sees it. ``revision``: the registry's revision when a
    script last changed this light (0: never), ``scripted``: whether it differs from the scene's
    own animation (overrides, a script's shadow or a scripted light), so the plan's precomputed
    views do not hold for it."""

    id: int
    path: str
    kind: str
    transform: np.ndarray
    emission: Emission
    diffuse: float
    specular: float
    cone_angle: float
    cone_softness: float
    focus: float
    visible: bool
    enabled: bool
    shadow: ShadowState | None
    revision: int
    scripted: bool
    values: Evaluated

    @property
    def shines(self) -> bool:
        """Switched on, visible and emitting: the light is in this frame's light block."""
        return self.enabled and self.visible and float(np.max(np.abs(self.emission.rgb))) > 0.0

    @property
    def casts(self) -> bool:
        """Shining with its shadow on: its shadow tiles are drawn this frame."""
        return self.shadow is not None and self.shadow.enabled and self.shines


@dataclass(frozen=True)
class FrameState:
    """The scene at time ``time``: lights with their shadows, instances, materials and cameras."""

    time: float
    lights: tuple[LightState, ...]
    instances: list[Evaluated]
    materials: list[Evaluated]
    cameras: list[Evaluated]
    ambient: np.ndarray


def evaluate_light(light_id: int, source: Light, overrides: dict[str, Any], enabled: bool,
                   shadow_enabled: bool | None, t: float, revision: int = 0, scripted: bool = False) -> LightState:
    """The one evaluation of a light per frame: ``source``'s tracks at ``t``, then ``overrides``.
    ``shadow_enabled`` is the script's shadow switch, None for a light without a shadow state."""
    values = evaluate(source, t)
    values.update(overrides)
    shadow = None
    if shadow_enabled is not None:
        s = values.shadow
        shadow = ShadowState(bool(s.enable) and shadow_enabled, int(s.resolution), str(s.filter), int(s.kernel),
                             float(s.bias), float(s.normal_offset),
                             tuple(float(c) for c in np.asarray(s.color).reshape(3)), float(s.distance),
                             float(s.falloff), float(s.falloff_gamma), values.shadow_link)
    return LightState(light_id, source.path, source.kind, np.asarray(values.transform, dtype=np.float64),
                      emission(values), float(values.diffuse), float(values.specular), float(values.cone_angle),
                      float(values.cone_softness), float(values.focus), bool(values.visible), enabled,
                      shadow, revision, scripted, values)


def frame_state(scene: Scene, lights: tuple[LightState, ...], t: float) -> FrameState:
    """The frame at ``t`` around already evaluated ``lights`` (the scene's lights are not re-read)."""
    return FrameState(t, lights, [evaluate(i, t) for i in scene.instances],
                      [evaluate(m, t) for m in scene.materials], [evaluate(c, t) for c in scene.cameras],
                      np.asarray(scene.ambient.at(t)))
