"""Luces: headless renderer of dynamic lights and shadows (USD or JSON scenes to EXR sequences).

    import renderer
    scene = renderer.load("scenes/courtyard.usda")
    renderer.render(scene, frames=[1, 2, 3], output="out/courtyard.####.exr")
    renderer.render("scenes/courtyard.usda", output="out/c.####.exr", client=dask_client)  # on a Dask cluster
"""
from __future__ import annotations

from .version import __version__

from pathlib import Path
from typing import Any

# Only the light error types at import: ``luces`` installs its signal handlers before numpy, GL,
# OpenImageIO or USD load (renderer/cli.py), so the package itself must import none of them.
from .errors import LucesError, RenderError, SceneError, ShaderError, UsageError


def load(path: str | Path, camera: str | None = None, strict: bool = False, default_light: str | None = None):
    """Load a USD stage, JSON scene or JSON render job into a Scene, environments reduced to SH."""
    return load_with_settings(path, camera, strict, default_light)[0]


def load_with_settings(path: str | Path, camera: str | None = None, strict: bool = False,
                       default_light: str | None = None) -> tuple[Any, dict[str, Any] | None]:
    """(Scene, the file's render settings) — settings from a JSON scene's ``render`` object or a
    render job; None for USD stages, whose settings are the CLI's. Either way the Scene has passed
    renderer/scene/checks.py. ``strict``: USD composition errors and missing dome maps are SceneErrors,
    not warnings. ``default_light`` (``camera`` or ``none``; None: the file's ``default_light``
    setting, else ``camera``) is what a scene with no lights is lit by
    (renderer/lighting/default_light.py)."""
    from .lighting.default_light import add_default_light
    from .lighting.environment import prepare_environment
    from .scene.checks import check_scene

    path = Path(path)
    settings = None
    if path.suffix.lower() == ".json":
        from .io.json_scene import is_job, load_job, load_json

        scene, settings = (load_job if is_job(path) else load_json)(path)
        if camera is not None:
            scene.cameras.insert(0, scene.cameras.pop(scene.cameras.index(scene.camera(camera))))
    else:
        from .io.usd import load_usd

        scene = load_usd(path, camera, strict)
    add_default_light(scene, default_light or (settings or {}).get("default_light") or "camera",
                      camera or (settings or {}).get("camera"))
    check_scene(scene)
    prepare_environment(scene, scene.up_axis, strict)
    return scene, settings


def render(scene, frames=None, output: str | None = None, *, width: int = 1280, height: int = 720,
           camera: str | None = None, half: bool = True, show_progress: bool = False, overwrite: bool = False,
           resume: bool = False, fail_fast: bool = False, client: Any = None, chunk: int | None = None,
           **settings: Any):
    """Render ``frames`` (default: the scene's range) to ``output`` (a ``####`` pattern) or memory.

    ``scene``: a Scene, or the path of a scene file or render job (loaded here). ``overwrite``:
    replace frames of the pattern that another render wrote with other settings. ``resume``: skip
    frames already written by this job. A frame that fails does so alone; FramesFailed then lists
    the failures (``fail_fast``: stop at the first). ``client``: a ``distributed.Client``; its
    workers render contiguous chunks of ``chunk`` frames, each reading the scene file by its path
    (docs/distributed.md), so in-memory edits of a Scene do not reach them."""
    from .frame_loop import RenderSettings, render_sequence

    scene_file = None
    if isinstance(scene, (str, Path)):
        scene_file, scene = scene, load(scene, camera)
    if frames is None:
        frames = [float(f) for f in range(int(scene.start), int(scene.end) + 1)]
    opts = RenderSettings(width=width, height=height, camera=camera, half=half, **settings)
    return render_sequence(scene, [float(f) for f in frames], output, opts, show_progress=show_progress,
                           overwrite=overwrite, resume=resume, fail_fast=fail_fast, client=client, chunk=chunk,
                           scene_file=scene_file)


def batch(jobs: list[str | Path], client: Any = None, **options: Any):
    """Render many render-job files as one pool of work (on ``client``'s workers, else here, one
    after another): a list of renderer.batch_jobs.JobOutcome, one per job, each with its result or its
    located error. ``options``: resume, fail_fast, overwrite, chunk, show_progress."""
    from .batch_jobs import batch as run_batch

    return run_batch(jobs, client, **options)


__all__ = ["load", "load_with_settings", "render", "batch", "LucesError", "RenderError", "SceneError", "ShaderError", "UsageError",
           "__version__"]
