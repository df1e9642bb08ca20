"""Measure error against run time over a sweep of quality settings, against the exact reference.

Prints a table (or --json), plots error vs ms/frame with the Pareto front, and with --budget picks
the cheapest settings on the front that meet it, written as a USD override layer you can render.
It measures at the size ``luces render`` would render (the JSON file's resolution, else 1280x720;
--width/--height as render's), since shadow error depends on how large a pixel is against a
texel; ``--size half`` or ``quarter`` scales that down for a quicker, less telling sweep.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from ..frames import frame_label, parse_frames
from ..progress import console, progress

SIZES = {"full": 1, "half": 2, "quarter": 4}  # --size: the render's width and height divided by this


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene file (.usda/.usdc/.usdz/.json)")
    parser.add_argument("--frames", help="frames to measure (default: first, middle and last)")
    parser.add_argument("--camera", help="camera prim path")
    parser.add_argument("--width", type=int, help="image width (default: as luces render: the JSON file's, else 1280)")
    parser.add_argument("--height", type=int, help="image height (default: the JSON file's, else 720)")
    parser.add_argument("--size", choices=list(SIZES), default="full",
                        help="measure at the render's size (full, the default), or half or a quarter of it a side")
    parser.add_argument("--budget", type=float, help="relative RMSE to meet: writes the cheapest settings that do")
    parser.add_argument("--plot", default="quality.png", help="error vs ms/frame plot (PNG), default quality.png")
    parser.add_argument("--write", default="quality_overrides.usda",
                        help="with --budget: USD layer with the chosen luces: attributes (default quality_overrides.usda)")
    parser.add_argument("--reference-samples", type=int, default=4,
                        help="reference rays per pixel side (default 4, as fine as the finest supersampling)")
    parser.add_argument("--json", action="store_true", help="results as JSON on stdout")


def measured_size(from_file: dict | None, width: int | None, height: int | None, size: str) -> tuple[int, int]:
    """The sweep's image size: what ``luces render`` would render (``width``/``height`` given,
    else the JSON file's resolution, else 1280x720), divided by ``size``'s factor."""
    from ..errors import UsageError

    file_width, file_height = (from_file or {}).get("resolution") or (1280, 720)
    width, height = width or int(file_width), height or int(file_height)
    if width < 1 or height < 1:
        raise UsageError(f"--width {width} --height {height}: an image needs a pixel a side", hint="e.g. --width 1280")
    return max(1, width // SIZES[size]), max(1, height // SIZES[size])


def run(args: argparse.Namespace) -> int:
    import renderer
    from ..errors import UsageError
    from ..io.usd_overrides import override_layer
    from ..tools.quality import cheapest_within, default_sweep, plot, run_sweep

    scene, from_file = renderer.load_with_settings(args.scene, camera=args.camera)
    width, height = measured_size(from_file, args.width, args.height, args.size)
    if args.frames:
        frames = parse_frames(args.frames)
    else:
        frames = sorted({float(scene.start), float(round((scene.start + scene.end) / 2)), float(scene.end)})
    if args.budget is not None and not args.budget > 0:
        raise UsageError(f"--budget {args.budget} must be a positive relative RMSE", hint="e.g. --budget 0.01")
    sweep = default_sweep(scene)
    with progress("quality", len(sweep), enabled=not args.json) as bar:
        results = run_sweep(scene, frames, width, height, args.camera, sweep,
                            reference_samples=args.reference_samples,
                            on_result=lambda r: bar.advance(r.setting.label))
    plot(results, args.plot, f"{Path(args.scene).name}, {width}x{height}, frames "
                              f"{', '.join(frame_label(f) for f in frames)}")
    chosen = cheapest_within(results, args.budget) if args.budget is not None else None
    if chosen is not None:
        relative = os.path.relpath(Path(args.scene).resolve(), Path(args.write).resolve().parent)
        s = chosen.setting
        Path(args.write).write_text(override_layer(
            scene, relative, {"resolution": s.shadow_resolution, "filter": s.shadow_filter, "kernel": s.kernel,
                              "cascades": s.cascades, "contact": float(s.contact)},
            s.supersample, s.shadow_budget_mib, msaa=s.msaa))
    if args.json:
        print(json.dumps({"scene": args.scene, "frames": frames, "width": width, "height": height,
                          "results": [r.to_dict() for r in results],
                          "budget": args.budget, "chosen": chosen.to_dict() if chosen else None}, indent=2))
    else:
        console.print(f"{width}x{height}", soft_wrap=True)
        console.print(f"{'setting':<24}{'ms/frame':>10}{'rel RMSE':>11}{'FLIP':>8}  shadow mismatch %", soft_wrap=True)
        for r in sorted(results, key=lambda r: r.ms_per_frame):
            mism = " ".join(f"{Path(k).name}={v:.2f}" for k, v in r.shadow_mismatch.items())
            flip = f"{r.flip:.4f}" if r.flip is not None else "-"
            console.print(f"{r.setting.label:<24}{r.ms_per_frame:>10.1f}{r.relative_rmse:>11.4f}{flip:>8}  {mism}"
                          f"{'  *front' if r.pareto else ''}", highlight=False, soft_wrap=True)
        console.print(f"plot: {args.plot}", soft_wrap=True)
        if args.budget is not None:
            if chosen is None:
                console.print(f"[yellow]no setting meets --budget {args.budget}[/]", soft_wrap=True)
            else:
                console.print(f"cheapest within {args.budget}: {chosen.setting.label} "
                              f"({chosen.ms_per_frame:.1f} ms/frame, rel RMSE {chosen.relative_rmse:.4f}); "
                              f"written to {args.write} (luces render {args.write})", soft_wrap=True)
    return 0 if args.budget is None or chosen is not None else 1
