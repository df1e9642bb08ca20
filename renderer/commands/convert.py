"""Write a JSON scene as a USD stage, for usdview, Blender or a USD pipeline.

The stage holds the same meshes, UsdPreviewSurface materials, UsdLux lights (ShapingAPI,
ShadowAPI, luces:shadow:* settings), cameras and animation (time samples), in metres with +Y up;
Luces renders it exactly like the JSON scene. Render settings stay in the JSON file.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UsageError
from ..progress import console


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="JSON scene (.json)")
    parser.add_argument("output", help="USD stage to write (.usda text, .usdc or .usd binary)")


def run(args: argparse.Namespace) -> int:
    from ..io.json_scene import load_json
    from ..io.usd_write import write_usd

    if Path(args.scene).suffix.lower() != ".json":
        raise UsageError(f"{args.scene} is not a JSON scene", hint="luces convert scene.json scene.usda")
    scene, _ = load_json(args.scene)
    for warning in scene.warnings + write_usd(scene, args.output):
        console.print(f"[yellow]warning:[/] {warning}", highlight=False)
    console.print(f"wrote {args.output}: {len(scene.instances)} instances, {len(scene.lights)} lights, "
                  f"{len(scene.cameras)} cameras, time codes {scene.start:g}-{scene.end:g}", highlight=False)
    return 0
