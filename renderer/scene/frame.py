"""The frame state: the scene at one time code with the registry's overrides applied, evaluated once.

Every light is evaluated here and nowhere else in the frame: its tracks at ``t``, the script's
overrides layered over them (like a USD session layer over the animation), its emission resolved
by renderer/scene/radiometry.py and its shadow state. Instances, materials and cameras become
frozen records here too. The plan, the passes, the light-block packer, the ray-cast reference and
``luces inspect`` read only these records; nothing downstream re-evaluates a light.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..errors import SceneError
from ..lighting import emission_texture
from ..lighting.emission_texture import EmissionTexture
from .model import DOME, Camera, DomeSettings, IesSettings, Instance, Light, Link, Material, Scene
from .radiometry import Emission, LightInputs, emission
from .track import Track


def _at(obj: Any, t: float) -> dict[str, Any]:
    """The dataclass ``obj``'s fields by name, each track replaced by its value at ``t``."""
    return {f.name: value.at(t) if isinstance(value := getattr(obj, f.name), Track) else value
            for f in fields(obj)}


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
    shadow_link: Link
    user_filter: int = -1  # the light's user shadow filter copy (docs/shaders.md); -1: the built-in ``filter``
    cascades: int = 0  # distant lights: luces:shadow:cascades (0: the plan chooses)
    cascade_split_lambda: float = 0.75
    contact: float = 0.0  # luces:shadow:contact (m); 0: no contact shadow


@dataclass(frozen=True)
class LightState:
    """One light at time t, as every pass sees it. ``revision``: the registry's revision when a
    script last changed this light (0: never), ``scripted``: whether it differs from the scene's
    own animation (overrides, a script's shadow or a scripted light), so the plan's precomputed
    views do not hold for it. ``dome``: a DomeLight's settings (None for other kinds)."""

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
    radius: float
    width: float
    height: float
    angle: float
    treat_as_point: bool
    normalize: bool
    visible: bool
    enabled: bool
    shadow: ShadowState | None
    dome: DomeSettings | None
    extracted_from: str | None
    revision: int
    scripted: bool
    light_model: int = 0  # the light's user light-model copy (docs/shaders.md); 0: the built-in model
    length: float = 1.0  # CylinderLight length (m, before the transform's scale)
    treat_as_line: bool = False
    light_link: Link = None  # collection:lightLink (renderer/scene/model.py in_collection); None: lights all
    ies: IesSettings | None = None  # ShapingAPI shaping:ies:*, its profile parsed; None: no profile
    texture: EmissionTexture | None = None  # a RectLight's inputs:texture:file (its mean is in ``emission``)

    @property
    def shines(self) -> bool:
        """Switched on, visible and emitting: the light is in this frame's light block."""
        return self.enabled and self.visible and float(np.max(np.abs(self.emission.rgb))) > 0.0

    @property
    def casts(self) -> bool:
        """Shining with its shadow on: its shadow tiles are drawn this frame."""
        return self.shadow is not None and self.shadow.enabled and self.shines


@dataclass(frozen=True)
class InstanceState:
    """One placement of a mesh at time t: ``mesh`` and ``material`` index the Scene's lists."""

    path: str
    mesh: int
    material: int
    transform: np.ndarray  # (4, 4) object-to-world
    visible: bool
    double_sided: bool
    cast_shadows: bool


@dataclass(frozen=True)
class MaterialState:
    """The UsdPreviewSurface inputs of one material at time t (renderer/scene/shading.py maps them)."""

    name: str
    diffuse_color: np.ndarray
    specular_color: np.ndarray
    use_specular_workflow: bool
    metallic: float
    roughness: float
    emissive_color: np.ndarray
    opacity: float


@dataclass(frozen=True)
class CameraState:
    """A camera at time t: camera-to-world (looking down -Z), lens in mm, clipping range in metres."""

    path: str
    transform: np.ndarray
    focal_length: float
    horizontal_aperture: float
    vertical_aperture: float
    near: float
    far: float
    horizontal_aperture_offset: float = 0.0
    vertical_aperture_offset: float = 0.0
    projection: str = "perspective"
    exposure: float = 0.0
    exposure_iso: float = 100.0
    exposure_time: float = 1.0
    exposure_f_stop: float = 1.0
    exposure_responsivity: float = 1.0

    def exposure_scale(self, stops: float = 0.0) -> float:
        """The factor on the image: UsdGeomCamera's ComputeLinearExposureScale, time * iso *
        2^exposure * responsivity / (100 * fStop^2), with ``stops`` (``--exposure``) added to exposure."""
        # In stops, so that extreme but valid inputs neither overflow nor underflow on the way.
        log2 = (math.log2(self.exposure_time) + math.log2(self.exposure_iso) + self.exposure + stops
                + math.log2(self.exposure_responsivity) - math.log2(100.0) - 2.0 * math.log2(self.exposure_f_stop))
        if not -126.0 <= log2 <= 127.0:
            raise SceneError(f"the camera's exposure inputs scale the image by 2^{log2:.4g}, beyond float32",
                             where=self.path, hint="keep exposure, exposure:iso, :time, :fStop and :responsivity "
                                                   "(and --exposure) to a scale within 2^-126..2^127")
        return 2.0 ** log2


@dataclass(frozen=True)
class FrameState:
    """The scene at time ``time``: lights with their shadows, instances, materials and cameras."""

    time: float
    lights: tuple[LightState, ...]
    instances: tuple[InstanceState, ...]
    materials: tuple[MaterialState, ...]
    cameras: tuple[CameraState, ...]
    ambient: np.ndarray

    def camera(self, path: str) -> CameraState:
        """The camera at prim ``path`` (the Scene's ``camera(path)`` chose it)."""
        return next(c for c in self.cameras if c.path == path)


def evaluate_light(light_id: int, source: Light, overrides: dict[str, Any], enabled: bool,
                   shadow_enabled: bool | None, t: float, revision: int = 0, scripted: bool = False,
                   light_model: int = 0, user_filter: int = -1) -> LightState:
    """The one evaluation of a light per frame: ``source``'s tracks at ``t``, then ``overrides``.
    ``shadow_enabled`` is the script's shadow switch, None for a light without a shadow state;
    ``light_model`` and ``user_filter`` number the light's user shader copies (the registry's)."""
    values = _at(source, t) | overrides
    shadow = None
    if shadow_enabled is not None:
        s = _at(source.shadow, t)
        shadow = ShadowState(bool(s["enable"]) and shadow_enabled, int(s["resolution"]), str(s["filter"]),
                             int(s["kernel"]), float(s["bias"]), float(s["normal_offset"]),
                             tuple(float(c) for c in np.asarray(s["color"]).reshape(3)), float(s["distance"]),
                             float(s["falloff"]), float(s["falloff_gamma"]), values["shadow_link"], user_filter,
                             int(s["cascades"]), float(s["cascade_split_lambda"]), float(s["contact"]))
    emitted = emission(LightInputs(**{f.name: values[f.name] for f in fields(LightInputs)}))
    texture = emission_texture.load(values["texture"]) if values["texture"] else None
    if texture is not None:  # the main pass lights with the image's mean (renderer/lighting/emission_texture.py)
        emitted = replace(emitted, rgb=emitted.rgb * texture.mean)
    return LightState(light_id, source.path, source.kind, np.asarray(values["transform"], dtype=np.float64),
                      emitted, float(values["diffuse"]), float(values["specular"]), float(values["cone_angle"]),
                      float(values["cone_softness"]), float(values["focus"]), float(values["radius"]),
                      float(values["width"]), float(values["height"]), float(values["angle"]),
                      bool(values["treat_as_point"]), bool(values["normalize"]), bool(values["visible"]), enabled,
                      shadow, source.dome, source.extracted_from, revision, scripted, light_model,
                      float(values["length"]), bool(values["treat_as_line"]), values["light_link"], source.ies,
                      texture)


def scene_light(index: int, source: Light, t: float) -> LightState:
    """A light as the scene alone has it at ``t`` (no script): every light but a dome has its shadow state."""
    return evaluate_light(index, source, {}, True, None if source.kind == DOME else True, t)


def instance_state(instance: Instance, t: float) -> InstanceState:
    v = _at(instance, t)
    return InstanceState(v["path"], int(v["mesh"]), int(v["material"]), np.asarray(v["transform"], dtype=np.float64),
                         bool(v["visible"]), bool(v["double_sided"]), bool(v["cast_shadows"]))


def material_state(material: Material, t: float, lights: tuple[LightState, ...] = ()) -> MaterialState:
    """The material at ``t``; a mesh light's material (``emitted_by``) adds its light's radiance
    as that light is this frame (off, or invisible: nothing added)."""
    v = _at(material, t)
    colour = {k: np.asarray(v[k], dtype=np.float64) for k in ("diffuse_color", "specular_color", "emissive_color")}
    if material.emitted_by is not None:
        light = next((light for light in lights if light.path == material.emitted_by), None)
        if light is not None and light.shines and light.emission.projected_area > 0.0:
            colour["emissive_color"] = colour["emissive_color"] + light.emission.rgb / light.emission.projected_area
    return MaterialState(v["name"], colour["diffuse_color"], colour["specular_color"], bool(v["use_specular_workflow"]),
                         float(v["metallic"]), float(v["roughness"]), colour["emissive_color"], float(v["opacity"]))


def camera_state(camera: Camera, t: float) -> CameraState:
    v = _at(camera, t)
    return CameraState(v["path"], np.asarray(v["transform"], dtype=np.float64), float(v["focal_length"]),
                       float(v["horizontal_aperture"]), float(v["vertical_aperture"]), float(v["near"]),
                       float(v["far"]), float(v["horizontal_aperture_offset"]), float(v["vertical_aperture_offset"]),
                       str(v["projection"]), float(v["exposure"]), float(v["exposure_iso"]),
                       float(v["exposure_time"]), float(v["exposure_f_stop"]), float(v["exposure_responsivity"]))


def frame_state(scene: Scene, t: float, lights: tuple[LightState, ...] | None = None) -> FrameState:
    """The frame at ``t``: around the registry's already evaluated ``lights`` (the scene's lights are
    not re-read), or with the scene's own lights (``scene_light``) where no registry drives them."""
    if lights is None:
        lights = tuple(scene_light(i, light, t) for i, light in enumerate(scene.lights))
    return FrameState(t, lights, tuple(instance_state(i, t) for i in scene.instances),
                      tuple(material_state(m, t, lights) for m in scene.materials),
                      tuple(camera_state(c, t) for c in scene.cameras), np.asarray(scene.ambient.at(t)))
