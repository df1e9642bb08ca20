"""The checks every Scene passes after loading, whichever format it came from.

The loaders check what only they can see (a USD attribute's type, a JSON pointer); what follows
from the Scene itself is checked here once, so that a scene ``luces validate`` accepts is not
refused at the first frame: the light count, each camera at every sampled time, and each light's
emission after radiometry, and that each light has a direction to emit along.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import SceneError
from ..limits import FLOAT32_MAX, MAX_LIGHTS
from .camera import camera_problem
from .frame import camera_state, scene_light
from .model import Light, Scene
from .track import Track


def check_scene(scene: Scene) -> None:
    """SceneError, with the file and the prim (or JSON name), for the first problem found."""
    if len(scene.lights) > MAX_LIGHTS:
        raise SceneError(f"the scene has {len(scene.lights)} lights, more than the limit of {MAX_LIGHTS}",
                         file=scene.source, hint=f"keep at most {MAX_LIGHTS} lights (dome lights included)")
    for camera in scene.cameras:
        for t in sample_times(scene, camera):
            problem = camera_problem(camera_state(camera, t))
            if problem is not None:
                raise SceneError(f"camera {problem} at time {t:g}", file=scene.source, where=camera.path,
                                 hint="author a positive focal length and apertures, 0 < near < far and an "
                                      "invertible transform")
    for light in scene.lights:
        times = sample_times(scene, light)
        for t in times:
            axis = np.asarray(light.transform.at(t), dtype=np.float64)[:3, 2]
            if not (np.all(np.isfinite(axis)) and float(np.abs(axis).max()) > 0.0):
                raise SceneError(f"light transform has no emission direction at time {t:g} (its Z axis is "
                                 f"{axis.tolist()})", file=scene.source, where=light.path,
                                 hint="lights emit along their -Z axis: do not scale a light to 0")
        check_emission(light, times, scene.source)


def check_emission(light: Light, times: list[float], file: str | None = None) -> None:
    """SceneError naming the light and the first of ``times`` where its emission, or the square of
    its emitter size (the shaders square it), is not finite in 32-bit float: such a light would
    turn whole frames inf or NaN on the GPU."""
    for t in times:
        out = scene_light(0, light, t).emission
        with np.errstate(over="ignore", invalid="ignore"):
            values = {"emission": np.abs(out.rgb), "emitter size squared": np.float64(out.shadow_radius) ** 2}
        for what, value in values.items():
            if not np.all(np.isfinite(value) & (value <= FLOAT32_MAX)):
                shown = ", ".join(f"{float(v):.3g}" for v in np.atleast_1d(value))
                raise SceneError(f"{what} is {shown} at time {t:g}, past 32-bit float range (3.4e38)",
                                 file=file, where=light.path,
                                 hint="lower inputs:intensity, inputs:exposure or the light's size")


def sample_times(scene: Scene, obj: object) -> list[float]:
    """The scene's start and end and every time sample of ``obj``'s tracks inside that range:
    between samples a track interpolates, so these are where each track reaches its extremes."""
    times = {float(scene.start), float(scene.end)}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        tracks = [value] if isinstance(value, Track) else \
            [getattr(value, g.name) for g in dataclasses.fields(value)] if dataclasses.is_dataclass(value) else []
        for track in tracks:
            if isinstance(track, Track) and len(track.times) > 1:
                inside = track.times[(track.times >= scene.start) & (track.times <= scene.end)]
                times.update(float(t) for t in np.asarray(inside))
    return sorted(times)
