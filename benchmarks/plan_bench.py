"""Times what the render plan saves; writes the plan section of docs/BENCHMARKS.md
(between <!-- plan:begin --> and <!-- plan:end -->; run: python benchmarks/plan_bench.py).

Cases: the demo sequence (scenes/courtyard.usda) with shadow-map reuse on and off, and
scenes/many_lights.usda (32 lights, 4 shadowed and animated; scenes/make_many_lights.py). The
cases render frame by frame *interleaved* on one GL context (frame 1 of every case, then frame 2
...), so the shared machine's load changes hit all of them alike. Each frame is split into the
renderer's own steps, each fenced with ctx.finish(): shadows (the shadow tiles the plan asks for,
plus the per-frame uploads), main pass, readback. Medians over the frames; frames/s is frames over
the summed frame times (in memory, no EXR writing).
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import write_section  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.plan import plan_report  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402

DOCS = ROOT / "docs" / "BENCHMARKS.md"


@dataclass
class Case:
    label: str
    scene: str
    reuse: bool
    renderer: Renderer | None = None
    steps: dict[str, list[float]] = field(default_factory=lambda: {"shadows": [], "main": [], "readback": []})
    setup_s: float = 0.0

    def frame(self, t: float) -> None:
        """One frame, its steps timed separately (what Renderer.frame does, in its order)."""
        r, ctx = self.renderer, self.renderer.ctx
        t0 = time.perf_counter()
        state = r.prepare(t)
        ctx.finish()
        t1 = time.perf_counter()
        r.draw_main(state)
        ctx.finish()
        t2 = time.perf_counter()
        r.read_back()
        t3 = time.perf_counter()
        for name, dt in zip(self.steps, (t1 - t0, t2 - t1, t3 - t2)):
            self.steps[name].append(dt * 1e3)

    def totals_ms(self) -> list[float]:
        return [sum(parts) for parts in zip(*self.steps.values())]


def run(width: int, height: int, count: int) -> tuple[list[Case], str]:
    ctx = create_context()
    cases = [Case("demo, reuse on", "courtyard.usda", True), Case("demo, reuse off", "courtyard.usda", False),
             Case("32 lights (4 shadowed, animated)", "many_lights.usda", True)]
    scenes = {name: renderer.load(ROOT / "scenes" / name) for name in {c.scene for c in cases}}
    frames = [float(f) for f in range(1, count + 1)]
    for case in cases:
        t0 = time.perf_counter()
        case.renderer = Renderer(scenes[case.scene], RenderSettings(width=width, height=height,
                                                                     shadow_reuse=case.reuse), ctx=ctx, frames=frames)
        case.setup_s = time.perf_counter() - t0
    for t in frames:
        for case in cases:
            case.frame(t)
    gl = renderer_string(ctx)
    for case in cases:
        case.renderer.release()
    return cases, gl


def section(cases: list[Case], gl: str, command: str, count: int) -> str:
    lines = ["## The render plan: reuse and left-out work", "",
             f"Made by `{command}` on {datetime.date.today().isoformat()}; machine: {platform.machine()}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()}, {platform.platform()}; "
             f"GL renderer: `{gl}`.", "",
             f"{count} frames per case, rendered interleaved on one context; medians of per-frame step times "
             "(each fenced with `ctx.finish()`). *shadows* is every shadow tile the plan draws that frame plus the "
             "frame's uploads; frames/s counts in-memory frames (no EXR writing).", "",
             "| case | frames/s | frame ms | shadows ms | main pass ms | readback ms | tiles drawn | maps reused "
             "| setup s |", "|---|---|---|---|---|---|---|---|---|"]
    for case in cases:
        c = case.renderer.counters
        med = {name: statistics.median(v) for name, v in case.steps.items()}
        totals = case.totals_ms()
        lines.append(f"| {case.label} | {len(totals) / (sum(totals) / 1e3):.2f} | {statistics.median(totals):.0f} | "
                     f"{med['shadows']:.0f} | {med['main']:.0f} | {med['readback']:.1f} | {c.shadow_passes} | "
                     f"{c.shadow_reuses} | {case.setup_s:.1f} |")
    on, off, many = cases
    # paired per frame (the same frame of both runs, rendered back to back), then the median
    shadow_ratio = statistics.median(b / a for a, b in zip(on.steps["shadows"], off.steps["shadows"]))
    speed = sum(off.totals_ms()) / sum(on.totals_ms())
    report = plan_report(many.renderer.plan, many.renderer.scene)
    lines += ["", f"Reuse draws the demo's two static spot maps once instead of on every frame: "
              f"{on.renderer.counters.shadow_passes} instead of {off.renderer.counters.shadow_passes} tiles, "
              f"the shadow step is {shadow_ratio:.2f}x faster (median of per-frame ratios) and the sequence "
              f"{speed:.2f}x faster in frames/s; the sun and the orbiting lamp's six cube faces still change every "
              "frame, and at this size the main pass (the same work in both runs: their difference is the "
              "machine's noise) dominates. In the many-lights scene the plan keeps "
              f"{len(many.renderer.plan.shadowed)} of {len(report['lights'])} lights in the shadow passes "
              f"({sum(1 for x in report['left_out'] if 'shadow:enable is false' in x)} have shadow:enable "
              "false, so they add no shadow tile: the shadow step draws "
              f"{many.renderer.counters.shadow_passes // len(many.steps['main'])} tiles a frame); all four move, so "
              "nothing is reused there.", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--frames", type=int, default=48, help="frames 1..N of each scene")
    parser.add_argument("--output", type=Path, default=DOCS)
    args = parser.parse_args()
    cases, gl = run(args.width, args.height, args.frames)
    command = f"python benchmarks/plan_bench.py --width {args.width} --height {args.height} --frames {args.frames}"
    text = section(cases, gl, command, args.frames)
    write_section(Path(args.output), "plan", text)
    print(text)


if __name__ == "__main__":
    main()
