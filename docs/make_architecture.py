"""Writes docs/architecture.md's module table and draws docs/images/architecture.png from the
package itself (run: python docs/make_architecture.py; --check exits 1 if the table is stale).

The table lists every module under renderer/ with the first line of its docstring (its one job);
the picture draws the data flow of the house plan with the modules each stage is made of.
"""
from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.doc_sections import markers, sections, write_section  # noqa: E402

PACKAGE = ROOT / "renderer"
DOC = ROOT / "docs" / "architecture.md"
PICTURE = ROOT / "docs" / "images" / "architecture.png"
SECTION = "modules"

# The frame's data flow, left to right: (stage, what flows out of it, module path prefixes).
STAGES = [
    ("scene file", ".usda .usdc .usdz .json", []),
    ("loaders", "Scene", ["io/usd.py", "io/json", "io/usd_"]),
    ("Scene", "plain timed data", ["scene/model.py", "scene/track.py", "scene/shapes.py", "scene/meshprep.py",
                                   "scene/inputs.py", "scene/checks.py", "scene/camera.py"]),
    ("registry", "light + shadow states, user shaders", ["gl/registry.py", "usershaders/"]),
    ("FrameState", "frozen per-frame records", ["scene/frame.py", "scene/radiometry.py", "scene/shading.py"]),
    ("plan", "variant, tiles, reuse", ["plan", "shadows/"]),
    ("passes", "pixels", ["frame_loop.py", "gl/"]),
    ("writer", "frame.####.exr", ["io/exr.py", "io/sequence"]),
]
AROUND = [("lighting", ["lighting/"]), ("reference", ["reference/"]),
          ("tools", ["tools/"]), ("commands", ["commands/", "cli.py"]), ("distributed", ["distributed/", "batch_jobs.py"]),
          ("shared", ["blocks.py", "errors.py", "limits.py", "frames.py", "resources.py", "progress.py", "version.py"])]


def modules() -> list[tuple[str, str]]:
    """(path relative to renderer/, first docstring line) of every module, sorted."""
    rows = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        rows.append((path.relative_to(PACKAGE).as_posix(), doc.strip().splitlines()[0] if doc.strip() else ""))
    return rows


def table() -> str:
    lines = ["| module | its one job (first line of its docstring) |", "|---|---|"]
    for name, first in modules():
        lines.append(f"| `renderer/{name}` | {first.replace('|', '/')} |")
    return "\n".join(lines)


def stage_modules(prefixes: list[str], taken: set[str]) -> list[str]:
    """The modules whose path starts with one of ``prefixes`` and that no earlier stage took."""
    names = [n for n, _ in modules() if not n.endswith("__init__.py") and any(n.startswith(p) for p in prefixes)]
    chosen = [n for n in names if n not in taken]
    taken.update(chosen)
    return chosen


def draw() -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    taken: set[str] = set()
    flow = [(title, out, stage_modules(prefixes, taken)) for title, out, prefixes in STAGES]
    around = [(title, stage_modules(prefixes, taken)) for title, prefixes in AROUND]
    fig, ax = plt.subplots(figsize=(16, 6.2), dpi=110)
    ax.set_xlim(0, len(flow)), ax.set_ylim(-3.9, 2.2), ax.axis("off")
    for i, (title, out, names) in enumerate(flow):
        height = 0.5 + 0.19 * len(names)
        ax.add_patch(FancyBboxPatch((i + 0.06, 1.6 - height), 0.78, height, boxstyle="round,pad=0.02",
                                    fc="#e8eef7", ec="#34558b"))
        ax.text(i + 0.45, 1.45, title, ha="center", va="center", fontsize=11, weight="bold")
        for k, name in enumerate(names):
            ax.text(i + 0.1, 1.2 - 0.19 * k, name, fontsize=7.5, family="monospace", va="center")
        if i + 1 < len(flow):
            ax.annotate("", xy=(i + 1.06, 1.45), xytext=(i + 0.86, 1.45),
                        arrowprops=dict(arrowstyle="->", color="#34558b", lw=1.6))
            ax.text(i + 0.96, 1.7 + 0.12 * (i % 2), out, ha="center", fontsize=7, color="#34558b")
    width = len(flow) / len(around)
    for j, (title, names) in enumerate(around):
        x = j * width
        height = 0.45 + 0.17 * len(names)
        ax.add_patch(FancyBboxPatch((x + 0.1, -1.5 - height), width - 0.3, height, boxstyle="round,pad=0.02",
                                    fc="#f3f0e6", ec="#8b7434"))
        ax.text(x + width / 2, -1.68, title, ha="center", fontsize=10, weight="bold")
        for k, name in enumerate(names):
            ax.text(x + 0.18, -1.92 - 0.17 * k, name, fontsize=7.5, family="monospace")
    ax.text(0, -1.15, "around the pipe", fontsize=9, style="italic", color="#8b7434")
    PICTURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(PICTURE, bbox_inches="tight")
    print("wrote", PICTURE)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/architecture.md's table is stale")
    args = parser.parse_args(argv)
    begin, end = markers(SECTION)
    if args.check:
        if sections(DOC.read_text()).get(SECTION) != f"{begin}\n{table()}\n{end}":
            print(f"{DOC}: the module table is stale: run python docs/make_architecture.py", file=sys.stderr)
            return 1
        return 0
    write_section(DOC, SECTION, table(), must_exist=True)
    draw()
    return 0


if __name__ == "__main__":
    sys.exit(main())
