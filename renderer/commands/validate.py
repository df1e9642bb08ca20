"""Check JSON scenes, render jobs and USD stages without rendering them.

For each FILE: what Luces would use, what it ignores and why, and every problem with where it is
(JSON pointer, line and column; USD prim path). Exit code 0 when every file is usable, else 1.
"Usable" means what ``luces render`` checks before its first frame passed: the load with its
post-load checks and the render plan (shadow budget and atlas), at the file's own settings.
"""
from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from ..errors import LucesError
from ..scene import Scene
from .job import add_scene_arguments, job_frames, job_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="JSON scene or job, or USD stage")
    parser.add_argument("-q", "--quiet", action="store_true", help="print only problems")
    parser.add_argument("--strict", action="store_true",
                        help="USD composition errors (missing sublayers, references, payloads; cycles) and "
                             "missing dome maps are errors")
    add_scene_arguments(parser)


def load_any(path: Path, strict: bool = False, default_light: str | None = None) -> tuple[str, Scene, dict | None]:
    """(what it is, Scene, render settings or None) of a JSON scene, JSON job or USD stage, loaded
    and checked as ``luces render`` loads it."""
    import renderer

    from ..io.json_scene import is_job

    kind = ("job" if is_job(path) else "scene") if path.suffix.lower() == ".json" else "USD stage"
    return (kind, *renderer.load_with_settings(path, strict=strict, default_light=default_light))


def plan_warnings(scene: Scene, settings: dict | None, shader_paths: tuple[str, ...] = (),
                  exposure: float | None = None, msaa: int | None = None, msaa_filter: str | None = None,
                  supersample: int | None = None) -> list[str]:
    """Plan the render as ``luces render`` would with the file's own settings; what the plan
    refuses raises here (a LucesError), what it changes comes back as warnings. User shaders
    are read and their uniforms checked as render checks them (GLSL compiles need a GL: render)."""
    from ..plan import make_plan
    from ..usershaders.report import user_shader_report

    frames = job_frames(scene, None, settings)
    opts = job_settings(scene, settings, shader_paths=shader_paths, exposure=exposure, msaa=msaa,
                        msaa_filter=msaa_filter, supersample=supersample)
    user_shader_report(scene, tuple(Path(p) for p in opts.shader_paths), opts.shader_remap)
    return make_plan(scene, frames, opts.plan_settings(), scene.camera(opts.camera)).warnings


def summary(scene: Scene) -> str:
    kinds = Counter(light.kind for light in scene.lights)
    lights = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
    animated = sum(inst.transform.is_animated for inst in scene.instances) + \
        sum(light.transform.is_animated for light in scene.lights)
    authored = sum(not cam.framing for cam in scene.cameras)
    cameras = f"{authored} cameras" if authored else "no camera (a framing camera is made)"
    return (f"{len(scene.meshes)} meshes, {len(scene.instances)} instances, {len(scene.materials)} materials, "
            f"lights: {lights}; {cameras}; frames {scene.start:g}-{scene.end:g} at "
            f"{scene.fps:g} fps; {animated} moving")


def run(args: argparse.Namespace) -> int:
    failed = 0
    for name in args.files:
        path = Path(name)
        try:
            kind, scene, settings = load_any(path, args.strict, args.default_light)
            planned = plan_warnings(scene, settings, tuple(args.shader_path), args.exposure, args.msaa,
                                    args.msaa_filter, args.supersample)
        except LucesError as err:
            failed += 1
            print(f"{name}: not usable")
            print("\n".join(f"  {line}" for line in str(err).splitlines()))
            continue
        if not args.quiet:
            print(f"{name}: ok ({kind}): {summary(scene)}")
            if settings is not None:
                w, h = settings["resolution"]
                print(f"  render: {w}x{h}, camera {settings['camera'] or scene.cameras[0].path}, "
                      f"{settings['format']}, output {settings['output']}")
            for light in scene.lights:
                if light.ies is not None:
                    print(f"  IES profile of {light.path}: {light.ies.describe()}")
        for warning in scene.warnings:
            print(f"  warning: {warning}")
        for warning in planned:
            print(f"  warning: {warning}")
    return 1 if failed else 0
