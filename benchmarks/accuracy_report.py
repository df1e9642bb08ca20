"""Regenerates docs/ACCURACY.md: every error-against-run-time study and the stress table, in one run.

Run: python benchmarks/accuracy_report.py [--only quality,shadows,sh,stress]

Each part is its own script and owns one marked section of the file (<!-- name:begin --> ...
<!-- name:end -->); this driver runs them in order and then puts the sections in a fixed order
under one introduction. Takes 15-25 minutes on a 2-core llvmpipe machine.
"""
from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import sections  # noqa: E402

DOC = ROOT / "docs" / "ACCURACY.md"
PARTS = {  # section name -> the command that writes it
    "quality-demo": [sys.executable, "benchmarks/quality_sweeps.py", "--part", "demo"],
    "sun-shadow-study": [sys.executable, "benchmarks/cascades_bench.py"],  # also docs/BENCHMARKS.md's 'cascades'
    "quality": [sys.executable, "benchmarks/quality_sweeps.py", "--part", "scenes"],
    "shadows": [sys.executable, "benchmarks/shadow_quality.py"],
    "sh": [sys.executable, "benchmarks/sh_accuracy.py"],
    "stress": [sys.executable, "tests/stress/report.py", "--heavy"],
}
INTRO = """# Accuracy

Error against run time, and numerical stability on stiff and extreme scenes. Everything below is
measured against the exact CPU reference (`renderer/reference/`: Embree ray casting, the same shading
model, exact visibility, brute-force dome irradiance) by the scripts named in each section, all run by
`python benchmarks/accuracy_report.py` (last run {date}). Timings are llvmpipe on a shared 2-core
machine: medians, and comparisons are within one run.

- [The demo at full size](#the-demo-at-full-size-1280x720): the `luces quality` sweep of the demo at
  1280x720, cascades and contact shadows among its axes, with the plot.
- [The sun-shadow study](#the-sun-shadow-study-demo-courtyard-1280x720): one map, 1 to 4 cascades, the
  plan's choice, contact shadows and `--supersample 2` on the demo at 1280x720, against the point and
  the area reference, and where the error lies.
- [Error against run time (`luces quality` sweeps)](#error-against-run-time-luces-quality-sweeps): the demo and the
  reference scenes over shadow-map size, filter and supersampling, with the Pareto front and the
  `--budget 0.01` check.
- [Shadow maps](#shadow-maps): mismatch against exact visibility over size and filter.
- [Spherical-harmonics environment lighting](#spherical-harmonics-environment-lighting): SH order, per
  vertex vs per pixel, sun extraction, projection cost.
- [Stress cases](#stress-cases): the stress suite, case by case.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", help="comma-separated parts to re-run (default: all)")
    parser.add_argument("--assemble", action="store_true", help="re-run nothing: only put the sections in order")
    args = parser.parse_args()
    chosen = [] if args.assemble else (args.only.split(",") if args.only else list(PARTS))
    for name in chosen:
        t0 = time.perf_counter()
        print(f"== {name}: {' '.join(PARTS[name][1:])}", flush=True)
        subprocess.run(PARTS[name], cwd=ROOT, check=True)
        print(f"== {name}: {time.perf_counter() - t0:.0f} s", flush=True)
    found = sections(DOC.read_text() if DOC.exists() else "")
    body = [found[name] for name in PARTS if name in found]
    DOC.write_text(INTRO.format(date=datetime.date.today().isoformat()) + "\n" + "\n\n".join(body) + "\n")


if __name__ == "__main__":
    main()
