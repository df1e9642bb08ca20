"""Error against run time of the demo and the shadow reference scenes (the `luces quality` sweep),
and the demo's --budget 0.01 check at 640x360: the 'quality' section of docs/ACCURACY.md; and the
sweep of the demo at the size it renders (1280x720, frame 1), as `luces quality
scenes/courtyard.usda --frames 1` runs it: the 'quality-demo' section, with its plot.

Run: python benchmarks/quality_sweeps.py [--part scenes|demo|all] [--width 320 --height 180]
"""
from __future__ import annotations

import argparse
import datetime
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import made_by, write_section  # noqa: E402
from benchmarks.reference_cache import pixel_area_reference  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.io.exr import read_exr  # noqa: E402
from renderer.tools.quality import plot, reference_frames, relative_rmse, run_sweep  # noqa: E402

SCENES = {"courtyard.usda": [1.0, 24.0, 48.0], "shadow_box.usda": [1.0], "pillar_ring.usda": [1.0],
          "spot_table.usda": [1.0]}


def sweep_section(width: int, height: int) -> list[str]:
    ctx = create_context()
    lines = [f"GL renderer: `{renderer_string(ctx)}`. Errors against the exact reference (Embree, "
             "4x4 rays per pixel, box-filtered); ms/frame median of 3 renders per frame after a warm-up.", ""]
    for name, frames in SCENES.items():
        scene = renderer.load(ROOT / "scenes" / name)
        results = run_sweep(scene, frames, width, height, ctx=ctx)
        image = ROOT / "docs" / "images" / f"quality_{Path(name).stem}.png"
        plot(results, str(image), f"{name}, {width}x{height}, frames {', '.join(f'{f:g}' for f in frames)}")
        lines += [f"### {name} ({width}x{height}, frames {', '.join(f'{f:g}' for f in frames)})", "",
                  f"![error vs run time, {name}](images/{image.name})", "",
                  *results_table(results), ""]
    return lines


def results_table(results: list) -> list[str]:
    """A sweep's results as markdown table lines, fastest first."""
    lines = ["| setting | ms/frame | rel. RMSE | mean HDR-FLIP | shadow mismatch % (per light) | front |",
             "|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda r: r.ms_per_frame):
        mismatch = ", ".join(f"{Path(k).name} {v:.3f}" for k, v in r.shadow_mismatch.items())
        flip = f"{r.flip:.4f}" if r.flip is not None else "-"
        lines.append(f"| {r.setting.label} | {r.ms_per_frame:.1f} | {r.relative_rmse:.4f} | {flip} | {mismatch} | "
                     f"{'yes' if r.pareto else ''} |")
    return lines


def budget_section() -> list[str]:
    """`luces quality` on the demo at 640x360 with --budget 0.01, timed; the choice re-rendered."""
    demo = ROOT / "scenes" / "courtyard.usda"
    with tempfile.TemporaryDirectory() as tmp:
        layer = Path(tmp) / "chosen.usda"
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "renderer.cli", "quality", str(demo), "--width", "640",
                               "--height", "360", "--budget", "0.01", "--plot", str(Path(tmp) / "q.png"),
                               "--write", str(layer)], capture_output=True, text=True, cwd=ROOT)
        seconds = time.perf_counter() - t0
        chosen = re.search(r"cheapest within 0.01: (.*?); written to", done.stdout + done.stderr)
        if done.returncode != 0 or not layer.exists():
            return [f"`luces quality` --budget 0.01 at 640x360: no setting met the budget "
                    f"(exit {done.returncode}, {seconds:.0f} s).", ""]
        out = Path(tmp) / "c.####.exr"
        subprocess.run([sys.executable, "-m", "renderer.cli", "render", str(layer), "--width", "640", "--height",
                        "360", "--float", "--quiet", "-o", str(out)], check=True, cwd=ROOT, capture_output=True)
        frames = sorted(Path(tmp).glob("c.*.exr"))
        scene = renderer.load(demo)
        errors = []
        for path in frames:
            t = float(path.name.split(".")[1])
            pixels, _ = read_exr(path)
            ref = reference_frames(scene, [t], 640, 360, None)[t][0]
            errors.append(relative_rmse(pixels.astype(np.float64), ref))
    return [f"`luces quality scenes/courtyard.usda --width 640 --height 360 --budget 0.01` took {seconds:.0f} s "
            f"here and chose: {chosen.group(1) if chosen else '?'}.", "",
            f"Rendering the written layer (`luces render chosen.usda`, all {len(frames)} frames of the demo) and "
            f"measuring it against the reference: relative RMSE max {max(errors):.4f}, mean "
            f"{float(np.mean(errors)):.4f} — {'meets' if max(errors) <= 0.01 else 'does NOT meet'} 0.01.", ""]


def demo_section(width: int, height: int) -> list[str]:
    """The demo's sweep at full size on frame 1 (the pixel-area reference at 1280x720 takes minutes
    and gigabytes a frame), plotted into docs/images/quality_courtyard_full.png."""
    ctx = create_context()
    gl = renderer_string(ctx)
    scene_file = ROOT / "scenes" / "courtyard.usda"
    ref = pixel_area_reference(scene_file, 1.0, width, height)
    results = run_sweep(renderer.load(scene_file), [1.0], width, height, ctx=ctx,
                        references={1.0: (ref.beauty, ref.visibility)})
    ctx.release()
    image = ROOT / "docs" / "images" / "quality_courtyard_full.png"
    plot(results, str(image), f"courtyard.usda, {width}x{height}, frame 1")
    lines = [f"## The demo at full size ({width}x{height})", "",
             made_by(f"python benchmarks/quality_sweeps.py --part demo --demo-size {width}x{height}", (width, height), gl)
             + " The sweep of `luces quality scenes/courtyard.usda --frames 1` (renderer/tools/quality.py: each "
             "axis of its table alone, then its combinations), against the exact reference with 4 x 4 rays a "
             "pixel, box-filtered; ms/frame the median of 3 renders after a warm-up, every shadow map redrawn "
             "on each. Each setting is timed on its own, one after another: on a shared machine its times "
             "drift with the load (docs/BENCHMARKS.md's cascade section times its settings in turn, frame by "
             "frame); the errors do not.", "", f"![error vs run time, the demo at {width}x{height}](images/{image.name})", "",
             *results_table(results)]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--part", choices=["scenes", "demo", "all"], default="all",
                        help="scenes: the 'quality' section; demo: the full-size 'quality-demo' section")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=180)
    parser.add_argument("--demo-size", default="1280x720", help="the demo sweep's WxH (default 1280x720)")
    parser.add_argument("--skip-budget", action="store_true", help="leave out the 640x360 --budget check")
    args = parser.parse_args()
    if args.part in ("demo", "all"):
        width, height = (int(v) for v in args.demo_size.split("x"))
        lines = demo_section(width, height)
        write_section(ROOT / "docs" / "ACCURACY.md", "quality-demo", "\n".join(lines), new_file="# Accuracy\n")
        print("\n".join(lines))
    if args.part == "demo":
        return
    lines = ["## Error against run time (`luces quality` sweeps)", "",
             f"Made by `python benchmarks/quality_sweeps.py{' --skip-budget' if args.skip_budget else ''}` on "
             f"{datetime.date.today().isoformat()}.", ""]
    lines += sweep_section(args.width, args.height)
    if not args.skip_budget:
        lines += ["### The demo's --budget 0.01 recommendation", ""] + budget_section()
    write_section(ROOT / "docs" / "ACCURACY.md", "quality", "\n".join(lines), new_file="# Accuracy\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
