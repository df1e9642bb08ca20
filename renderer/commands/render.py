"""Render a USD stage or JSON scene to an EXR sequence.

Frames as usdrecord takes them (1:48, 1:48x2, 1,5,9); output names with #### or %04d.
"""
from __future__ import annotations

import argparse
import logging
import statistics
from pathlib import Path

from ..frames import outside_range_warning
from ..progress import console
from .job import job_frames, job_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene file (.usda/.usdc/.usdz/.json)")
    parser.add_argument("-o", "--output", help="output pattern, default out/<scene>.####.exr")
    parser.add_argument("--frames", help="frames to render, default the scene's whole range")
    parser.add_argument("--camera", help="camera prim path, default the first camera")
    parser.add_argument("--width", type=int, help="image width in pixels (default: the JSON file's, else 1280)")
    parser.add_argument("--height", type=int, help="image height in pixels (default: the JSON file's, else 720)")
    parser.add_argument("--float", dest="float32", action="store_true", help="32-bit float EXRs (default half)")
    parser.add_argument("--specular", choices=["blinn-phong", "phong"], help="override the scene's specular model")
    parser.add_argument("--aov", action="append", default=[], choices=["shadow", "Z", "N"],
                        help="extra EXR channels: 'shadow' (shadow.<light> visibility per shadowed light), "
                             "'Z' (camera depth, m), 'N' (world normal N.X N.Y N.Z); repeat for several")
    parser.add_argument("--shadow-resolution", type=int, help="shadow-map size for every light (default: per light, 1024)")
    parser.add_argument("--shadow-filter", choices=["hard", "pcf", "pcss"], help="shadow filter for every light")
    parser.add_argument("--shadow-budget", type=int, metavar="MIB",
                        help="GPU memory for shadow maps; larger maps are halved to fit (default 256)")
    parser.add_argument("--no-shadow-reuse", action="store_true",
                        help="re-render every shadow map on every frame (for checking the plan)")
    parser.add_argument("--no-shadow-slope-clamp", action="store_true",
                        help="leave the casters' slope-scaled depth offset unclamped: shadow edges nearer the "
                             "exact ones, but light leaks along inside corners (docs/shadows.md, Bias)")
    parser.add_argument("--supersample", type=int, help="k x k samples per pixel (default 1, or the scene's "
                        "luces:supersample layer setting)")
    parser.add_argument("--strict", action="store_true",
                        help="treat USD composition problems (missing layers, references, payloads) as errors")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing frames of the output pattern that another render made (other "
                             "resolution, channels or settings); without it such frames stop the render")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def warn(text: str) -> None:
    console.print(f"[yellow]warning:[/] {text}", highlight=False, soft_wrap=True)


def run(args: argparse.Namespace) -> int:
    import renderer
    from ..cli import deferred_signals
    from ..frame_loop import render_sequence

    if Path(args.scene).suffix.lower() != ".json":
        with deferred_signals():  # USD's module loader prints an interrupt and leaves broken modules
            from ..io import usd  # noqa: F401

    logging.basicConfig(level=logging.WARNING, format="luces: %(message)s")
    scene, from_file = renderer.load_with_settings(args.scene, camera=args.camera, strict=args.strict)
    from_file = from_file or {}  # a JSON scene's or job's render settings; the command line wins
    for warning in scene.warnings:
        warn(warning)
    frames = job_frames(scene, args.frames, from_file)
    note = outside_range_warning(frames, scene.start, scene.end)
    if note:
        warn(note)
    output = args.output or from_file.get("output") or f"out/{Path(args.scene).stem}.####.exr"
    settings = job_settings(scene, from_file, width=args.width, height=args.height, camera=args.camera,
                            half=False if args.float32 else None, specular_model=args.specular,
                            shadow_resolution=args.shadow_resolution, shadow_filter=args.shadow_filter,
                            shadow_budget_mib=args.shadow_budget,
                            shadow_reuse=False if args.no_shadow_reuse else None,
                            shadow_slope_clamp=False if args.no_shadow_slope_clamp else None,
                            aovs=tuple(args.aov) or None, supersample=args.supersample)
    result = render_sequence(scene, frames, output, settings, show_progress=not args.quiet, overwrite=args.overwrite,
                             on_plan=lambda plan: [warn(w) for w in plan.warnings], warn=warn)
    if result.float_frames:
        warn(f"{len(result.float_frames)} frames hold values above half float's 65504 and were written as 32-bit "
             f"float instead (first: frame {result.float_frames[0]:g}); use --float to write every frame as float")
    mean_ms = statistics.fmean(result.ms_per_frame) if result.ms_per_frame else 0.0
    folder = Path(output).parent
    c = result.counters
    console.print(f"rendered {len(result.files)} frames, {mean_ms:.1f} ms/frame mean, "
                  f"{len(result.files) / result.wall_seconds:.2f} frames/s, into {folder}/  "
                  f"[dim]({result.gl_renderer})[/]", highlight=False, soft_wrap=True)
    console.print(f"[dim]programs compiled {c.programs_compiled}, shadow tiles drawn {c.shadow_passes}, "
                  f"shadow maps reused {c.shadow_reuses}, bytes uploaded {c.bytes_uploaded}, "
                  f"SH projections {c.sh_projections} ({c.sh_cache_hits} from cache)[/]",
                  highlight=False, soft_wrap=True)
    return 0
