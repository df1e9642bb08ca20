"""Check JSON scenes, render jobs and USD stages without rendering them.

For each FILE: what Luces would use, what it ignores and why, and every problem with where it is
(JSON pointer, line and column; USD prim path). Exit code 0 when every file is usable, else 1.
"""
from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from ..errors import LucesError
from ..scene import Scene


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="JSON scene or job, or USD stage")
    parser.add_argument("-q", "--quiet", action="store_true", help="print only problems")


def _is_job(path: Path) -> bool:
    """A JSON job names its scene; anything unreadable goes to the scene loader to be explained."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(doc, dict) and "scene" in doc


def load_any(path: Path) -> tuple[str, Scene, dict | None]:
    """(what it is, Scene, render settings or None) of a JSON scene, JSON job or USD stage."""
    if path.suffix.lower() == ".json":
        from ..io.json_scene import load_job, load_json

        if _is_job(path):
            return ("job", *load_job(path))
        return ("scene", *load_json(path))
    from ..io.usd import load_usd

    return "USD stage", load_usd(path), None


def summary(scene: Scene) -> str:
    kinds = Counter(light.kind for light in scene.lights)
    lights = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
    animated = sum(inst.transform.is_animated for inst in scene.instances) + \
        sum(light.transform.is_animated for light in scene.lights)
    return (f"{len(scene.meshes)} meshes, {len(scene.instances)} instances, {len(scene.materials)} materials, "
            f"lights: {lights}; {len(scene.cameras)} cameras; frames {scene.start:g}-{scene.end:g} at "
            f"{scene.fps:g} fps; {animated} moving")


def run(args: argparse.Namespace) -> int:
    failed = 0
    for name in args.files:
        path = Path(name)
        try:
            kind, scene, settings = load_any(path)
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
        for warning in scene.warnings:
            print(f"  ignored: {warning}")
    return 1 if failed else 0
