"""Runs the stress suite and writes its table (case, expectation, outcome, numbers) into
docs/ACCURACY.md and docs/stress.md, between <!-- stress:begin --> and <!-- stress:end -->.

    python tests/stress/report.py            # the default subset (as in the README test command)
    python tests/stress/report.py --heavy    # everything, the 1000-frame sequence included

It also draws the cases whose failures are visible (PICTURES) into docs/images/stress/<case>.png:
the render and the exact reference side by side (one exposure, the reference's peak), and each
shadowed light's AOV next to the reference's visibility (grey: not reached), so the state before
and after a fix can be compared.

The suite runs in this process through pytest with a small plugin that keeps, per test, its
outcome, its docstring (the expectation it asserts) and the numbers it recorded with pytest's
``record_property`` (tests/stress/helpers.py ``record``). Outside the markers neither file is
touched, and each is re-read just before it is written, since other scripts write other sections.
"""
from __future__ import annotations

import argparse
import datetime
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TARGETS = (ROOT / "docs" / "ACCURACY.md", ROOT / "docs" / "stress.md")
IMAGES = ROOT / "docs" / "images" / "stress"
PICTURES = {"transforms": 96, "camera_inside_room": 64, "clip_1e-4_1e5": 128, "clip_1e-4_1e5_speck": 128,
            "normals_zero_flipped": 65}  # size
# Cases also drawn as <case>.before.png with the settings that show what their fix fixed.
BEFORE = {"clip_1e-4_1e5_speck": {"reversed_depth": False}, "camera_inside_room": {"shadow_slope_clamp": False}}
SHARED_NUMBERS = ("nonfinite", "exr_nonfinite", "exr_frames_differing")  # the common checks, shown once


@dataclass
class Row:
    test: str  # file::name[param] within tests/stress
    doc: str = ""
    outcome: str = "not run"
    reason: str = ""
    numbers: dict[str, Any] = field(default_factory=dict)


class Collector:
    """pytest plugin: one Row per test, in collection order."""

    def __init__(self) -> None:
        self.rows: dict[str, Row] = {}

    def pytest_collection_modifyitems(self, items) -> None:
        for item in items:
            doc = " ".join((item.function.__doc__ or "").split())
            self.rows[item.nodeid] = Row(item.nodeid.split("tests/stress/", 1)[-1], doc)

    def pytest_runtest_logreport(self, report) -> None:
        row = self.rows.get(report.nodeid)
        if row is None or (report.when != "call" and report.passed):
            return
        row.numbers.update(dict(report.user_properties))
        if hasattr(report, "wasxfail"):
            row.outcome = "known failure" if report.skipped else "fixed (xpass)"
            row.reason = report.wasxfail
        elif report.failed:
            row.outcome = "FAILED" if report.when == "call" else f"ERROR in {report.when}"
            row.reason = str(report.longrepr).strip().splitlines()[-1][:300]
        elif report.when == "call":
            row.outcome = "pass"


def _number(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def draw(case: str, size: int, ctx, suffix: str = "", **settings: Any) -> Path:
    """docs/images/stress/<case><suffix>.png: render | reference | per light: AOV | reference
    visibility, rendered with ``settings``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    sys.path.insert(0, str(HERE))
    from helpers import aov, load_case, render_frames
    from renderer.reference import render as reference
    from renderer.tools.tonemap import srgb_encode

    scene = load_case(case)
    t = float(scene.start)
    r, frames = render_frames(scene, ctx, [t], size, **settings)
    ref = reference(scene, t, size, size)
    peak = max(float(np.max(ref.beauty[..., :3])), 1e-30)
    panels = [("render", srgb_encode(frames[t][..., :3] / peak)),
              ("reference", srgb_encode(ref.beauty[..., :3] / peak))]
    for s in r.plan.shadowed:
        name = s.path.rsplit("/", 1)[-1]
        panels += [(f"{name} shadow AOV", aov(r, frames[t], s.path)),
                   (f"{name} reference", np.nan_to_num(ref.visibility[s.path], nan=0.5))]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.4 * len(panels), 2.7))
    for axis, (title, image) in zip(axes, panels):
        axis.imshow(np.clip(image, 0.0, 1.0), cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
        axis.set_title(title, fontsize=8)
        axis.axis("off")
    fig.suptitle(f"{case}{suffix} ({size}x{size}, {r.depth.description} depth)", fontsize=9)
    fig.tight_layout()
    IMAGES.mkdir(parents=True, exist_ok=True)
    path = IMAGES / f"{case}{suffix}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def table(rows: list[Row], command: str, seconds: float, gl: str, pictures: list[Path]) -> str:
    counts: dict[str, int] = {}
    for row in rows:
        counts[row.outcome] = counts.get(row.outcome, 0) + 1
    summary = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    lines = ["## Stress cases", "",
             f"Made by `{command}` on {datetime.date.today().isoformat()}, {platform.machine()}, GL: `{gl}`; "
             f"{len(rows)} tests in {seconds:.0f} s: {summary}. The cases are the scene files of `scenes/stress/` "
             "(each states its expectation in its layer `doc`; `scenes/stress/make_stress.py` writes them); "
             "`docs/stress.md` says what every case checks and how. Every rendering case also asserts finite "
             "output in all channels (float frames and EXRs read back), no pixel above the closed-form energy bound "
             "`radiance_bound`, and byte-identical EXRs from two renders (fresh and shared GL context; OIIO's "
             "DateTime stamp blanked, see `test_exr_bytes_do_not_depend_on_the_clock`); their counts (`nonfinite`, "
             "`exr_nonfinite`, `exr_frames_differing`) are left out of the numbers where they are 0."
             + (" *known failure* = `xfail(strict=True)`: the test fails for the stated reason, a bug or limit "
                "reported to the lead, and turns into an error once fixed." if "known failure" in counts else ""), "",
             "| case | test | expectation | outcome | numbers |", "|---|---|---|---|---|"]
    for row in rows:
        case = str(row.numbers.get("case", ""))
        numbers = ", ".join(f"{k} {_number(v)}" for k, v in row.numbers.items()
                            if k != "case" and not (k in SHARED_NUMBERS and v == 0))
        outcome = f"**{row.outcome}**: {row.reason}" if row.reason else row.outcome
        lines.append(f"| {_cell(case)} | `{_cell(row.test.split('::', 1)[-1])}` | {_cell(row.doc)} | "
                     f"{_cell(outcome)} | {_cell(numbers)} |")
    if pictures:
        lines += ["", "Cases whose failures can be seen (render and reference at one exposure, the reference's peak; "
                  "shadow AOVs next to the reference's visibility, grey where the light does not reach):", ""]
        lines += [f"![{p.stem}](images/stress/{p.name})" for p in pictures]
    return "\n".join(lines + [""])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--heavy", action="store_true", help="include the heavy cases (1000-frame sequence)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from benchmarks.doc_sections import write_section
    from renderer.gl.context import create_context, renderer_string

    collector = Collector()
    marker = "heavy or not heavy" if args.heavy else "not heavy"
    start = time.perf_counter()
    code = pytest.main([str(HERE), "-q", "-p", "no:cacheprovider", "-m", marker, "--rootdir", str(ROOT)],
                       plugins=[collector])
    seconds = time.perf_counter() - start
    rows = [r for r in collector.rows.values() if r.outcome != "not run"]
    command = "python tests/stress/report.py" + (" --heavy" if args.heavy else "")
    ctx = create_context()
    try:
        gl = renderer_string(ctx)
        pictures = [draw(case, size, ctx) for case, size in PICTURES.items()]
        for case, settings in BEFORE.items():
            draw(case, PICTURES[case], ctx, ".before", **settings)
    finally:
        ctx.release()
    text = table(rows, command, seconds, gl, pictures)
    for path in TARGETS:
        write_section(path, "stress", text, new_file="# Accuracy\n")
        print(f"wrote the stress table ({len(rows)} tests) into {path.relative_to(ROOT)}")
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
