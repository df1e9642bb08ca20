"""What a render will use, resolved once for ``render``, ``validate`` and ``inspect``: the
command line wins over the file's settings (a JSON scene's ``render`` object or a job), which win
over the stage's layer settings (``luces:supersample``, ``luces:msaa``, ``luces:shadowBudget``) and the defaults.
So ``luces validate`` checks exactly the frames and settings ``luces render`` will render."""
from __future__ import annotations

import argparse
from typing import Any

from ..errors import SceneError
from ..frames import parse_frames
from ..lighting.default_light import DEFAULT_LIGHTS
from ..plan.antialiasing import MSAA_FILTERS
from ..scene import Scene


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    """What render, validate and inspect read a scene with: ``--default-light``, passed to
    ``renderer.load_with_settings(default_light=...)`` (renderer/lighting/default_light.py; the
    file's setting, else camera), ``--shader-path`` for job_settings(shader_paths=...), and
    ``--supersample``, ``--msaa``/``--msaa-filter`` for job_settings(supersample=..., msaa=...,
    msaa_filter=...): the plan depends on them (a light's "auto" shadow filter on supersampling)."""
    parser.add_argument("--default-light", choices=DEFAULT_LIGHTS,
                        help="a scene with no lights: camera (a distant light from the camera, the default) "
                             "or none (it renders black)")
    parser.add_argument("--exposure", type=float, metavar="EV",
                        help="stops added to the camera's exposure (UsdGeomCamera exposure and its "
                             "iso, time, fStop, responsivity): the beauty is scaled by 2^EV, AOVs are not")
    parser.add_argument("--supersample", type=int, help="k x k samples per pixel (default 1, or the scene's "
                        "luces:supersample layer setting)")
    parser.add_argument("--msaa", type=int, metavar="4|8",
                        help="coverage samples per pixel for geometry edges, shaded once per pixel (default 1: off, "
                             "or the file's msaa / luces:msaa; docs/antialiasing.md); combines with --supersample")
    parser.add_argument("--msaa-filter", choices=MSAA_FILTERS,
                        help="how MSAA's samples become a pixel: box (its own samples' mean, the default) or "
                             "blackman-harris (a 2-pixel window over its and its neighbours' samples)")
    parser.add_argument("--shader-path", action="append", default=[], metavar="DIR",
                        help="a folder user shader files are looked up in, after the scene file's own "
                             "(docs/shaders.md); repeat for several")


def job_frames(scene: Scene, spec: str | None, from_file: dict[str, Any] | None) -> list[float]:
    """The frames named on the command line, else in the file, else the scene's whole range."""
    from_file = from_file or {}
    if spec is not None:
        return parse_frames(spec)
    if from_file.get("frames"):
        return [float(f) for f in from_file["frames"]]
    frames = [float(f) for f in range(int(scene.start), int(scene.end) + 1)]
    if not frames:
        raise SceneError(f"the scene's time range {scene.start:g}..{scene.end:g} holds no frames",
                         file=scene.source, hint="set an end time code not before the start, or pass --frames")
    return frames


def job_settings(scene: Scene, from_file: dict[str, Any] | None, **given: Any):
    """RenderSettings, validated: ``given`` are RenderSettings fields from the command line, None
    where not given."""
    from ..frame_loop import RenderSettings

    from_file = from_file or {}
    width, height = from_file.get("resolution") or (1280, 720)
    fallback = {
        "width": int(width), "height": int(height), "camera": from_file.get("camera"),
        "half": from_file.get("format", "half") == "half",
        "shadow_resolution": from_file.get("shadow_resolution"),
        "shadow_budget_mib": int(scene.render_defaults.get("shadow_budget_mib", 256)),
        "supersample": int(scene.render_defaults.get("supersample", 1)),
        "msaa": int(from_file.get("msaa") or scene.render_defaults.get("msaa", 1)),
        "msaa_filter": from_file.get("msaa_filter") or "box",
        "aovs": tuple(sorted({a.split(".")[0] for a in from_file.get("aovs", [])})),
        "shader_remap": dict(from_file.get("shaders") or {}),
    }
    # --shader-path folders come first, then the file's own
    given["shader_paths"] = tuple(given.get("shader_paths") or ()) + tuple(from_file.get("shader_paths") or ())
    chosen = {**fallback, **{name: value for name, value in given.items() if value is not None}}
    settings = RenderSettings(**chosen)
    settings.validate()
    return settings
