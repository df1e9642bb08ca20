"""The default light: a stage with no lights is lit from the camera, as usdrecord lights one.

22 of 65 public stages we tried hold no light; rendered as authored they are black. ``camera``
(the default) gives such a scene one DistantLight that follows the render camera and shines along
its view, with a one-line warning; ``none`` keeps it dark, with a warning that says so. A scene
with any light is never given another.
"""
from __future__ import annotations

import math

from ..errors import UsageError
from ..scene import DISTANT, Light, Scene, ShadowSettings, Track

DEFAULT_LIGHTS = ("camera", "none")
CAMERA_LIGHT = "/__luces_camera_light"


def add_default_light(scene: Scene, mode: str = "camera", camera: str | None = None) -> None:
    """Give a light-less ``scene`` the default light of ``mode``, from the camera at path
    ``camera`` (None: the first, the one a render uses when none is named).

    The camera light's angle is 0, so its intensity is the irradiance it gives (docs/radiometry.md):
    pi, so that a Lambertian surface facing the camera shows its albedo. It casts no shadow, since
    seen from the camera every shadow it casts is hidden behind its caster."""
    if mode not in DEFAULT_LIGHTS:
        raise UsageError(f"default light {mode!r} is not one of {', '.join(DEFAULT_LIGHTS)}",
                         hint="camera (a distant light from the camera) or none (no light: black)")
    if scene.lights:
        return
    if mode == "none":
        scene.warnings.append("the scene has no lights: it renders black (default light: none)")
        return
    view = scene.camera(camera)
    scene.lights.append(Light(path=CAMERA_LIGHT, kind=DISTANT, transform=view.transform,
                              intensity=Track.constant(math.pi), angle=Track.constant(0.0),
                              shadow=ShadowSettings(enable=Track.constant(False))))
    scene.warnings.append(f"the scene has no lights: lighting it with a camera light (a distant light along "
                          f"{view.path}'s view; default light 'none' keeps it black)")
