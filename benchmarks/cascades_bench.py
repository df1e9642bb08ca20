"""What cascades and contact shadows cost on the demo: writes the '## Cascades and contact shadows'
section of docs/BENCHMARKS.md (run: python benchmarks/cascades_bench.py [--width 640 --height 360]).

Renders scenes/courtyard.usda frames 1..N (the sun turns, so its maps are redrawn every frame)
with the sun's shadow in 1, 2, 3 and 4 cascades, and with the plan's cascades plus a 0.3 m
contact march on every light; reports the median ms per frame (shadow passes, contact pre-pass,
main pass and readback; the first frame, which compiles, is left out) and the frame-1 relative
RMSE of the beauty against the exact reference.
"""
from __future__ import annotations

import argparse
import datetime
import platform
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import write_section  # noqa: E402
from benchmarks.shadow_quality import relative_rmse  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402
from renderer.reference import render as reference  # noqa: E402

SCENE = ROOT / "scenes" / "courtyard.usda"


def demo(cascades: int, contact: float):
    scene = load_usd(SCENE)
    for light in scene.lights:
        if light.kind == "distant":
            light.shadow = replace(light.shadow, cascades=cascades)
        if light.kind != "dome":
            light.shadow = replace(light.shadow, contact=contact)
    return scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--frames", type=int, default=6)
    args = parser.parse_args()
    ctx = create_context()
    frames = [float(t) for t in range(1, args.frames + 1)]
    ref = reference(demo(1, 0.0), 1.0, args.width, args.height)
    rows = []
    for label, cascades, contact in (("1 map", 1, 0.0), ("2 cascades", 2, 0.0), ("3 cascades", 3, 0.0),
                                     ("4 cascades", 4, 0.0), ("plan's cascades + contact 0.3 m", 0, 0.3)):
        renderer = Renderer(demo(cascades, contact), RenderSettings(width=args.width, height=args.height),
                            ctx=ctx, frames=frames)
        try:
            times, first = [], None
            for t in frames:
                start = time.perf_counter()
                image = renderer.frame(t)
                times.append(time.perf_counter() - start)
                first = image if first is None else first
            count = renderer.plan.shadowed[0].cascades
        finally:
            renderer.release()
        rows.append(f"| {label} | {count} | {1000 * statistics.median(times[1:]):.1f} | "
                    f"{100 * relative_rmse(first, ref.beauty):.2f} % |")
        print(rows[-1])
    body = "\n".join([
        "## Cascades and contact shadows (demo courtyard)", "",
        f"`python benchmarks/cascades_bench.py --width {args.width} --height {args.height} --frames {args.frames}` "
        f"on {datetime.date.today().isoformat()}, {platform.machine()} ({platform.processor() or 'cpu'}); "
        f"GL renderer: `{renderer_string(ctx)}`. Median of frames 2..{args.frames} (the sun turns: every "
        "frame redraws its maps); RMSE of frame 1 against the exact reference.", "",
        "| sun shadow | sun tiles | ms / frame | relative RMSE |", "|---|---|---|---|", *rows])
    write_section(ROOT / "docs" / "BENCHMARKS.md", "cascades", body)
    ctx.release()


if __name__ == "__main__":
    main()
