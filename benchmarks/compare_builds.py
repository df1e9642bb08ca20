"""Compares the demo's two speed ratios between two commits (default: an earlier one and HEAD),
measured in one session with the two builds interleaved, and writes the result into
docs/BENCHMARKS.md (run: python benchmarks/compare_builds.py --base REV [--head REV] [--pairs 3]).
Both commits are checked out into temporary worktrees, so edits in the working tree do not count.

The ratios are render_bench.py's: the main pass over the trivial Lambert floor (shadows off), and
the shadowed frame over its depth passes plus the shadowless main pass. Each is a ratio of times
taken in the same run, so it is steadier than a time; interleaving base and head, pair by pair,
lets slow and fast moments of a shared machine fall on both builds alike.
"""
from __future__ import annotations

import argparse
import datetime
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.doc_sections import write_section  # noqa: E402

RATIOS = {"main / floor": r"\| ratio main / floor[^|]*\| ([0-9.]+) \|",
          "shadowed frame / (depth + shadowless main)": r"\| ratio frame / \(depth passes[^|]*\| ([0-9.]+) \|"}
GL = re.compile(r"GL renderer: `([^`]+)`")


def bench(tree: Path, size: tuple[int, int], runs: int) -> tuple[dict[str, float], str]:
    """One render_bench.py run of the tree at ``tree``: its ratios and GL renderer string."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "bench.md"
        subprocess.run([sys.executable, "benchmarks/render_bench.py", "--width", str(size[0]), "--height",
                        str(size[1]), "--runs", str(runs), "--output", str(out)], cwd=tree, check=True,
                       env={**os.environ, "PYTHONPATH": str(tree)}, stdout=subprocess.DEVNULL)
        text = out.read_text()
    gl = GL.search(text)
    return {name: float(re.search(pattern, text).group(1)) for name, pattern in RATIOS.items()}, \
        gl.group(1) if gl else "unknown"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the earlier commit to compare with")
    parser.add_argument("--head", default="HEAD", help="the later commit (default HEAD)")
    parser.add_argument("--pairs", type=int, default=3, help="base/head runs, interleaved")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--output", type=Path, default=ROOT / "docs" / "BENCHMARKS.md")
    args = parser.parse_args()
    base_rev, head_rev = (subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, check=True,
                                         capture_output=True, text=True).stdout.strip() for rev in (args.base, args.head))
    results: dict[str, list[dict[str, float]]] = {"base": [], "head": []}
    gl = ""
    with tempfile.TemporaryDirectory() as folder:
        trees = {"base": (Path(folder) / "base", base_rev), "head": (Path(folder) / "head", head_rev)}
        for tree, rev in trees.values():
            subprocess.run(["git", "worktree", "add", "--detach", str(tree), rev], cwd=ROOT, check=True,
                           capture_output=True)
        try:
            for pair in range(args.pairs):
                for name, (tree, _) in trees.items():
                    ratios, gl = bench(tree, (args.width, args.height), args.runs)
                    results[name].append(ratios)
                    print(f"pair {pair + 1} {name}: {ratios}", flush=True)
        finally:
            for tree, _ in trees.values():
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, check=True)
    rows = ["| ratio | base, each run | head, each run | base median | head median | change |", "|---|---|---|---|---|---|"]
    for ratio in RATIOS:
        base = [r[ratio] for r in results["base"]]
        head = [r[ratio] for r in results["head"]]
        b, h = statistics.median(base), statistics.median(head)
        rows.append(f"| {ratio} | {', '.join(f'{x:.2f}' for x in base)} | {', '.join(f'{x:.2f}' for x in head)} "
                    f"| {b:.2f} | {h:.2f} | {100 * (h / b - 1):+.1f} % |")
    body = "\n".join([
        f"## This tree against {base_rev}", "",
        f"Made by `python benchmarks/compare_builds.py --base {base_rev} --pairs {args.pairs}` on "
        f"{datetime.date.today().isoformat()} at {head_rev}: render_bench.py at {args.width}x{args.height}, "
        f"{args.runs} runs, base and head interleaved, on `{gl}`. Lower is better.", ""] + rows)
    write_section(args.output, "build-comparison", body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
