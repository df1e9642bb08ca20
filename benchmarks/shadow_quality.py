"""Shadow-map error against run time: writes the '## Shadow maps' section of docs/ACCURACY.md and
docs/images/shadow_quality.png (run: python benchmarks/shadow_quality.py).

Sweeps shadow-map size (256 ... 4096) and filter (hard, PCF of 1, 2 and 4 hardware taps per axis, PCSS) on the
four reference scenes at 320x180 and measures, against the exact reference (Embree):
- mismatch %: pixels whose per-light visibility is on the other side of 0.5, outside a band
  around the reference's true shadow edges (its edge mask dilated by one pixel) and where the
  reference is defined (not NaN), pooled over every shadowed light;
- beauty RMSE relative to the reference beauty's RMS;
- ms per shadow pass (one atlas tile, median) and ms per frame (shadow passes + main pass +
  readback, median), each fenced with ctx.finish().

The metric functions are also what tests/test_shadows.py asserts with.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import write_section  # noqa: E402

SCENES = ("courtyard.usda", "shadow_box.usda", "pillar_ring.usda", "spot_table.usda")
SIZES = (256, 512, 1024, 2048, 4096)
FILTERS = (("hard", "hard", 1), ("pcf", "pcf", 1), ("pcf2", "pcf", 2), ("pcf-wide", "pcf", 4), ("pcss", "pcss", 1))
DEFAULT = ("pcf", 1024)  # the defaults of ShadowSettings: filter pcf, kernel 1, resolution 1024


def _shift(mask: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``mask`` moved by (dy, dx) pixels, False where nothing moved in."""
    out = np.zeros_like(mask)
    h, w = mask.shape
    out[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = \
        mask[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
    return out


def _dilate(mask: np.ndarray) -> np.ndarray:
    out = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out |= _shift(mask, dy, dx)
    return out


def edge_band(reference: np.ndarray) -> np.ndarray:
    """The reference's true shadow edges (defined pixels with a defined 8-neighbour on the other
    side of 0.5), dilated by one pixel."""
    defined = ~np.isnan(reference)
    lit = defined & (reference > 0.5)
    edge = np.zeros_like(defined)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            edge |= defined & _shift(defined, dy, dx) & (_shift(lit, dy, dx) != lit)
    return _dilate(edge)


@dataclass(frozen=True)
class Mismatch:
    bad: int  # compared pixels whose visibility is on the wrong side of 0.5
    compared: int  # defined pixels outside the edge band
    shadowed: int  # compared pixels the reference has in shadow

    @property
    def fraction(self) -> float:
        return self.bad / max(self.compared, 1)

    def __add__(self, other: "Mismatch") -> "Mismatch":
        return Mismatch(self.bad + other.bad, self.compared + other.compared, self.shadowed + other.shadowed)


def visibility_mismatch(visibility: np.ndarray, reference: np.ndarray) -> Mismatch:
    """Compare a rendered visibility AOV channel (H, W) with the reference's (NaN: not applicable)."""
    use = ~np.isnan(reference) & ~edge_band(reference)
    truth = reference > 0.5
    bad = use & ((visibility > 0.5) != truth)
    return Mismatch(int(bad.sum()), int(use.sum()), int((use & ~truth).sum()))


def relative_rmse(beauty: np.ndarray, reference: np.ndarray) -> float:
    """RMS of the RGB difference over the reference's RMS (both (H, W, >=3))."""
    diff = beauty[..., :3].astype(np.float64) - reference[..., :3]
    return float(np.sqrt(np.mean(diff ** 2)) / max(np.sqrt(np.mean(reference[..., :3].astype(np.float64) ** 2)),
                                                    1e-30))


# -- the sweep -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Row:
    scene: str
    filter: str  # label: hard, pcf, pcf2, pcf-wide, pcss
    size: int
    mismatch: Mismatch
    rmse: float
    ms_pass: float  # one tile
    ms_frame: float


def _median_ms(fn, ctx, runs: int) -> float:
    from render_bench import median_ms  # benchmarks/ is on sys.path when this script runs

    return median_ms(fn, ctx, runs, warmup=1)


def measure(name: str, ctx, ref, width: int, height: int, label: str, filt: str, kernel: int, size: int,
            runs: int) -> Row:
    """One scene at one (filter, size): visibility mismatch and beauty error at frame 1, then timings
    with every shadow map redrawn each frame (shadow reuse off: the cost of moving lights)."""
    from dataclasses import replace

    import renderer
    from renderer.frame_loop import Renderer, RenderSettings

    scene = renderer.load(ROOT / "scenes" / name)
    for light in scene.lights:
        light.shadow = replace(light.shadow, kernel=kernel)
    settings = RenderSettings(width, height, shadow_resolution=size, shadow_filter=filt, aovs=("shadow",),
                              shadow_reuse=False, shadow_budget_mib=4096)
    r = Renderer(scene, settings, ctx=ctx, frames=[1.0])
    pixels = r.frame(1.0)
    mismatch = Mismatch(0, 0, 0)
    for k, s in enumerate(r.plan.shadowed):
        mismatch = mismatch + visibility_mismatch(pixels[..., 4 + k], ref.visibility[s.path])
    rmse = relative_rmse(pixels, ref.beauty)
    work, state = r.work_for(1.0), r.frame_state(1.0)
    tiles = sum(s.tiles for s in r.plan.shadowed)
    ms_pass = _median_ms(lambda: r.shadow_pass.draw_shadows(work, state), ctx, runs) / tiles
    ms_frame = _median_ms(lambda: r.frame(1.0), ctx, runs)
    r.release()
    return Row(name, label, size, mismatch, rmse, ms_pass, ms_frame)


def summary(rows: list[Row]) -> dict[tuple[str, int], tuple[float, float, float, float]]:
    """Per (filter, size) over the scenes: pooled mismatch %, mean RMSE %, mean ms/pass, mean ms/frame."""
    out = {}
    for label, _, _ in FILTERS:
        for size in SIZES:
            sel = [r for r in rows if r.filter == label and r.size == size]
            pooled = sum((r.mismatch for r in sel), Mismatch(0, 0, 0))
            out[label, size] = (100 * pooled.fraction, 100 * statistics.fmean(r.rmse for r in sel),
                                statistics.fmean(r.ms_pass for r in sel), statistics.fmean(r.ms_frame for r in sel))
    return out


def knee(points: list[tuple[float, float]]) -> int:
    """Index of the knee of a falling error-vs-cost curve: the point farthest below the chord from
    the first to the last point, both axes scaled to [0, 1] (the Kneedle construction)."""
    x = np.array([p[0] for p in points], dtype=np.float64)
    y = np.array([p[1] for p in points], dtype=np.float64)
    x = (x - x.min()) / max(np.ptp(x), 1e-30)
    y = (y - y.min()) / max(np.ptp(y), 1e-30)
    chord = y[0] + (y[-1] - y[0]) * (x - x[0]) / max(x[-1] - x[0], 1e-30)
    return int(np.argmax(chord - y))


def plot(table: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, column, title in ((axes[0], 0, "visibility mismatch (%)"), (axes[1], 1, "beauty RMSE (% of RMS)")):
        for label, _, _ in FILTERS:
            xs = [table[label, s][3] for s in SIZES]
            ys = [table[label, s][column] for s in SIZES]
            ax.plot(xs, ys, marker="o", label=label)
            for s, x, y in zip(SIZES, xs, ys):
                ax.annotate(str(s), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        x, y = table[DEFAULT][3], table[DEFAULT][column]
        ax.scatter([x], [y], s=180, facecolors="none", edgecolors="black", zorder=5, label="default (pcf, 1024)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
            axis.set_minor_formatter(ticker.NullFormatter())
        ax.set_xlabel("ms per frame (mean of the four scenes, every map redrawn)")
        ax.set_ylabel(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.suptitle("Shadow maps against the exact reference (320x180, frame 1)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(rows: list[Row], table: dict, command: str, machine: dict, width: int, height: int) -> str:
    lines = ["## Shadow maps", "",
             f"Made by `{command}` on {machine['date']}; {machine['cpu']}, GL renderer `{machine['gl']}`. Each "
             f"scene ({', '.join(SCENES)}) at {width}x{height}, frame 1, against the exact reference "
             "(`renderer/reference/`, Embree shadow rays). The machine is shared: its load average was "
             f"{machine['load'][0]:.1f} at the start and {machine['load'][1]:.1f} at the end, so the times "
             "are inflated and move by tens of percent between runs; the errors do not move.", "",
             "- **mismatch**: pixels whose per-light visibility (shadow AOV) lies on the other side of 0.5 "
             "from the reference's, pooled over the scene's shadowed lights, leaving out pixels where the "
             "reference is NaN (no hit, N.L <= 0, outside a cone) and a band around the true shadow edges "
             "(the reference's edge mask dilated by one pixel): what remains are wrong shadows, not edges "
             "moved by a texel. tests/test_shadows.py asserts < 0.5 % at the defaults.",
             "- **RMSE**: root mean square of the beauty's RGB difference over the reference beauty's RMS "
             "(edges included: this is where filtering shows).",
             "- **ms/pass**: one atlas tile's depth pass (all the light's tiles drawn, divided by their "
             "number); **ms/frame**: shadow passes + main pass + readback with every map redrawn (shadow "
             "reuse off), medians, fenced with `ctx.finish()`.",
             "- filters: `hard` one texel; `pcf` one hardware-compared bilinear tap (2x2 texels, the "
             "default); `pcf2` `luces:shadow:kernel = 2` (3x3 texels); `pcf-wide` "
             "`luces:shadow:kernel = 4` (5x5 texels); `pcss` blocker search and Poisson taps sized by the "
             "light.", "",
             "![error against time](images/shadow_quality.png)", "",
             "### Over the four scenes", "",
             "| filter | size | mismatch % (pooled) | beauty RMSE % (mean) | ms/pass (mean) | ms/frame (mean) |",
             "|---|---|---|---|---|---|"]
    for (label, size), (mis, rmse, ms_pass, ms_frame) in table.items():
        mark = " **(default)**" if (label, size) == DEFAULT else ""
        lines.append(f"| {label}{mark} | {size} | {mis:.3f} | {rmse:.2f} | {ms_pass:.1f} | {ms_frame:.1f} |")
    lines += ["", knee_statement(table), "", "### Per scene", "",
              "| scene | filter | size | mismatch % | wrong / compared px | RMSE % | ms/pass | ms/frame |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.scene} | {r.filter} | {r.size} | {100 * r.mismatch.fraction:.3f} | "
                     f"{r.mismatch.bad} / {r.mismatch.compared} | {100 * r.rmse:.2f} | {r.ms_pass:.1f} | "
                     f"{r.ms_frame:.1f} |")
    return "\n".join(lines)


def knee_statement(table: dict) -> str:
    """Where the default sits on the default filter's curve, in measured numbers."""
    label, default_size = DEFAULT
    curve = [(table[label, s][3], table[label, s][0]) for s in SIZES]
    rmse_curve = [(table[label, s][3], table[label, s][1]) for s in SIZES]
    k, k_rmse = SIZES[knee(curve)], SIZES[knee(rmse_curve)]
    i = SIZES.index(default_size)
    up = table[label, SIZES[i + 1]]
    here = table[DEFAULT]
    def verdict(at: int) -> str:
        return "on it" if at == default_size else ("before it" if at > default_size else "past it")

    return (f"**Knee.** On the `{label}` curve the knee (Kneedle: the point farthest below the chord, both "
            f"axes normalised) is at {k} for mismatch and at {k_rmse} for beauty RMSE: the defaults "
            f"({label}, {default_size}) sit {verdict(k)} for mismatch and {verdict(k_rmse)} for RMSE. "
            f"From {default_size} to {SIZES[i + 1]} the mismatch goes {here[0]:.3f} % -> "
            f"{up[0]:.3f} % and the RMSE {here[1]:.2f} % -> {up[1]:.2f} % for {here[3]:.1f} -> {up[3]:.1f} "
            f"ms/frame ({up[3] / here[3]:.2f}x)." + ("" if all(a[0] < b[0] for a, b in zip(curve, curve[1:])) else
            " The times on this curve do not grow monotonically with the map size (the shared machine's load "
            "changed during the sweep), so where the knee lies in time is uncertain by that much."))


def sweep(width: int, height: int, runs: int) -> tuple[list[Row], dict]:
    import renderer
    from renderer.gl.context import create_context
    from renderer.reference import render as reference

    ctx = create_context()
    load = os.getloadavg()[0]
    rows: list[Row] = []
    for name in SCENES:
        ref = reference(renderer.load(ROOT / "scenes" / name), 1.0, width, height)
        for label, filt, kernel in FILTERS:
            for size in SIZES:
                row = measure(name, ctx, ref, width, height, label, filt, kernel, size, runs)
                rows.append(row)
                print(f"{name:18s} {label:9s} {size:5d}  mismatch {100 * row.mismatch.fraction:7.3f} %  "
                      f"RMSE {100 * row.rmse:6.2f} %  {row.ms_pass:7.1f} ms/pass  {row.ms_frame:7.1f} ms/frame",
                      flush=True)
    machine = {"date": datetime.date.today().isoformat(), "gl": ctx.info["GL_RENDERER"],
               "cpu": f"{platform.machine()}, {os.cpu_count()} cores", "load": (load, os.getloadavg()[0])}
    return rows, machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=180)
    parser.add_argument("--runs", type=int, default=3, help="timed repetitions per measurement (median)")
    parser.add_argument("--output", default=str(ROOT / "docs" / "ACCURACY.md"))
    parser.add_argument("--plot", default=str(ROOT / "docs" / "images" / "shadow_quality.png"))
    parser.add_argument("--rows", help="JSON file of measurements: written after a sweep; if it exists, read "
                                       "instead of measuring (to rewrite the section and the plot)")
    args = parser.parse_args()
    command = "python benchmarks/shadow_quality.py" + "".join(
        f" --{k} {v}" for k, v in (("width", args.width), ("height", args.height), ("runs", args.runs))
        if v != parser.get_default(k))
    if args.rows and Path(args.rows).exists():
        saved = json.loads(Path(args.rows).read_text())
        rows = [Row(**{**r, "mismatch": Mismatch(**r["mismatch"])}) for r in saved["rows"]]
        machine, command = saved["machine"], saved["command"]
    else:
        rows, machine = sweep(args.width, args.height, args.runs)
        if args.rows:
            Path(args.rows).write_text(json.dumps({"command": command, "machine": machine,
                                                   "rows": [asdict(r) for r in rows]}, indent=1))
    table = summary(rows)
    plot(table, Path(args.plot))
    write_section(Path(args.output), "shadows", section(rows, table, command, machine, args.width, args.height),
                  new_file="# Accuracy\n")
    print(knee_statement(table))


if __name__ == "__main__":
    main()
