"""Render a USD stage or JSON scene to an EXR sequence.

Frames as usdrecord takes them (1:48, 1:48x2, 1,5,9); output names with #### or %04d.
"""
from __future__ import annotations

import argparse
import logging
import statistics
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from ..errors import UsageError
from ..frames import outside_range_warning
from ..progress import console
from .job import add_scene_arguments, job_frames, job_settings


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
    parser.add_argument("--strict", action="store_true",
                        help="treat USD composition problems (missing layers, references, payloads) as errors")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing frames of the output pattern that another render made (other "
                             "resolution, channels or settings); without it such frames stop the render")
    parser.add_argument("--resume", action="store_true",
                        help="skip frames already written by this job (same luces:sceneHash, luces:settings and "
                             "luces:version); render the others, naming those it replaces")
    parser.add_argument("--fail-fast", action="store_true",
                        help="stop at the first frame that fails (default: render the others, then list the failures)")
    add_scene_arguments(parser)
    add_cluster_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """--workers, --scheduler, --chunk and --gpus: where the frames are rendered (render and batch)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="render on a local Dask cluster of N worker processes (one thread and one GL "
                            "context each; the 'distributed' extra)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="render on an existing Dask cluster: a scheduler address (tcp://host:8786) or a "
                            "dask-jobqueue config file (.yaml/.json; docs/distributed.md)")
    parser.add_argument("--chunk", type=int, metavar="FRAMES",
                        help="frames per task sent to a worker (default: from the frame and worker counts)")
    parser.add_argument("--gpus", metavar="0,1,...",
                        help="EGL devices, one worker each (default: $LUCES_EGL_DEVICE, else the default display)")


def warn(text: str) -> None:
    console.print(f"[yellow]warning:[/] {text}", highlight=False, soft_wrap=True)


def print_failures(failures: list, jobs: list[str] | None = None) -> None:
    """The failed frames (renderer.frame_loop.FrameFailure) as a table: frame, where, error; with
    ``jobs`` (one name per failure) a job column first."""
    from rich.table import Table

    table = Table(title=f"{len(failures)} failed frames", title_justify="left")
    columns = (["job"] if jobs else []) + ["frame", "where", "error"]
    for column in columns:
        table.add_column(column, overflow="fold")
    for i, failure in enumerate(failures):
        table.add_row(*([jobs[i]] if jobs else []), f"{failure.frame:g}", failure.where or "-", failure.error)
    console.print(table)


def cluster_request(args: argparse.Namespace) -> tuple[int | None, str | None, tuple[int, ...]]:
    """(workers, scheduler, gpus) from the command line, checked: several --gpus without --workers
    or --scheduler mean one local worker per GPU."""
    from ..distributed.devices import parse_gpus

    gpus = parse_gpus(args.gpus) if args.gpus else ()
    workers = args.workers
    if workers is not None and workers < 1:
        raise UsageError(f"--workers {workers}: need at least 1", hint="--workers 2 starts two worker processes")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk {args.chunk}: need at least 1 frame", hint="leave it out to let Luces choose")
    if workers is None and args.scheduler is None and len(gpus) > 1:
        workers = len(gpus)
    return workers, args.scheduler, gpus


def run(args: argparse.Namespace) -> int:
    import renderer
    from ..cli import deferred_signals
    from ..frame_loop import FramesFailed, render_sequence

    if Path(args.scene).suffix.lower() != ".json":
        with deferred_signals():  # USD's module loader prints an interrupt and leaves broken modules
            from ..io import usd  # noqa: F401

    logging.basicConfig(level=logging.WARNING, format="luces: %(message)s")
    scene, from_file = renderer.load_with_settings(args.scene, camera=args.camera, strict=args.strict,
                                                   default_light=args.default_light)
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
                            aovs=tuple(args.aov) or None, supersample=args.supersample,
                            shader_paths=tuple(args.shader_path), exposure=args.exposure, msaa=args.msaa,
                            msaa_filter=args.msaa_filter)
    workers, scheduler, gpus = cluster_request(args)
    device = gpus[0] if gpus and workers is None and scheduler is None else None
    with cluster_client(workers, scheduler, gpus) as client:
        try:
            result = render_sequence(scene, frames, output, settings, show_progress=not args.quiet,
                                     overwrite=args.overwrite, on_plan=lambda plan: [warn(w) for w in plan.warnings],
                                     warn=warn, resume=args.resume, fail_fast=args.fail_fast, device=device,
                                     client=client, chunk=args.chunk, scene_file=args.scene,
                                     strict=args.strict)
        except FramesFailed as failed:
            print_failures(failed.result.failed)
            report(failed.result, output)
            raise
    report(result, output)
    return 0


@contextmanager
def cluster_client(workers: int | None, scheduler: str | None, gpus: tuple[int, ...]) -> Iterator[Any]:
    """A Dask client for --workers or --scheduler (renderer/distributed/cluster.py), else None:
    without either the render stays in this process and Dask is never imported."""
    if workers is None and scheduler is None:
        yield None
        return
    from ..distributed.cluster import open_client

    with open_client(workers=workers, scheduler=scheduler, gpus=gpus) as client:
        yield client


def report(result: Any, output: str) -> None:
    """The summary lines after a render: frames, speed, where, and what the renderer did."""
    if result.float_frames:
        warn(f"{len(result.float_frames)} frames hold values above half float's 65504 and were written as 32-bit "
             f"float instead (first: frame {result.float_frames[0]:g}); use --float to write every frame as float")
    mean_ms = statistics.fmean(result.ms_per_frame) if result.ms_per_frame else 0.0
    folder = Path(output).parent
    c = result.counters
    rate = len(result.files) / result.wall_seconds if result.wall_seconds > 0 else 0.0
    resumed = f", {len(result.resumed)} skipped as already rendered (--resume)" if result.resumed else ""
    console.print(f"rendered {len(result.files)} frames{resumed}, {mean_ms:.1f} ms/frame mean, "
                  f"{rate:.2f} frames/s, into {folder}/  "
                  f"[dim]({result.gl_renderer or 'no GL context needed'})[/]", highlight=False, soft_wrap=True)
    console.print(f"[dim]programs compiled {c.programs_compiled}, shadow tiles drawn {c.shadow_passes}, "
                  f"shadow maps reused {c.shadow_reuses}, bytes uploaded {c.bytes_uploaded}, "
                  f"SH projections {c.sh_projections} ({c.sh_cache_hits} from cache)[/]",
                  highlight=False, soft_wrap=True)
