"""Render a USD stage or JSON scene to an EXR sequence.

Frames as usdrecord takes them (1:48, 1:48x2, 1,5,9); output names with #### or %04d.
"""
from __future__ import annotations

import argparse
import logging
import statistics
from pathlib import Path

from ..frames import parse_frames
from ..progress import console


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene file (.usda/.usdc/.usdz/.json)")
    parser.add_argument("-o", "--output", help="output pattern, default out/<scene>.####.exr")
    parser.add_argument("--frames", help="frames to render, default the scene's whole range")
    parser.add_argument("--camera", help="camera prim path, default the first camera")
    parser.add_argument("--width", type=int, default=1280, help="image width in pixels (default 1280)")
    parser.add_argument("--height", type=int, default=720, help="image height in pixels (default 720)")
    parser.add_argument("--float", dest="float32", action="store_true", help="32-bit float EXRs (default half)")
    parser.add_argument("--specular", choices=["blinn-phong", "phong"], help="override the scene's specular model")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    import renderer
    from ..render import RenderSettings, render_sequence

    logging.basicConfig(level=logging.WARNING, format="luces: %(message)s")
    scene = renderer.load(args.scene, camera=args.camera)
    for warning in scene.warnings:
        console.print(f"[yellow]warning:[/] {warning}", highlight=False)
    frames = parse_frames(args.frames) if args.frames else \
        [float(f) for f in range(int(scene.start), int(scene.end) + 1)]
    output = args.output or f"out/{Path(args.scene).stem}.####.exr"
    settings = RenderSettings(width=args.width, height=args.height, camera=args.camera,
                              half=not args.float32, specular_model=args.specular)
    result = render_sequence(scene, frames, output, settings, show_progress=not args.quiet)
    mean_ms = statistics.fmean(result.ms_per_frame) if result.ms_per_frame else 0.0
    folder = Path(output).parent
    console.print(f"rendered {len(result.files)} frames, {mean_ms:.1f} ms/frame mean, "
                  f"{len(result.files) / result.wall_seconds:.2f} frames/s, into {folder}/  "
                  f"[dim]({result.gl_renderer})[/]", highlight=False)
    return 0
