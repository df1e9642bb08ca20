"""MSAA against supersampling on the demo: error against the exact reference (area-sampled: 4x4
rays a pixel, box-filtered), the part of it at geometry edges, frame time, and how often the main
pass's fragment shader runs; writes its section of docs/BENCHMARKS.md (docs/antialiasing.md says
what the columns mean).

Run: python benchmarks/msaa_bench.py [--width 1280 --height 720] [--frames 1] [--repeats 5]
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import made_by, write_section  # noqa: E402
from benchmarks.reference_cache import SAMPLES as REFERENCE_SAMPLES, pixel_area_reference  # noqa: E402
from renderer.errors import RenderError  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.gl.entry_points import gl_function  # noqa: E402
from renderer.tools.quality import relative_rmse  # noqa: E402

SETTINGS = {"1x": {}, "--msaa 4": {"msaa": 4}, "--msaa 4 --msaa-filter blackman-harris":
            {"msaa": 4, "msaa_filter": "blackman-harris"}, "--msaa 8": {"msaa": 8}, "--supersample 2": {"supersample": 2}}
GL_FRAGMENT_SHADER_INVOCATIONS = 0x82F4  # ARB_pipeline_statistics_query
GL_QUERY_RESULT = 0x8866


def edge_errors(pixels: np.ndarray, ref: np.ndarray, edge: np.ndarray) -> tuple[float, float]:
    """(the edge pixels' part of the relative RMSE, their share of the squared error): with E the
    edge part and O the rest, relative RMSE^2 = E^2 + O^2."""
    squared = ((pixels[..., :3].astype(np.float64) - ref[..., :3]) ** 2).sum(axis=-1)
    scale = np.sqrt(np.mean(ref[..., :3] ** 2))
    part = np.sqrt(squared[edge].sum() / (3 * squared.size)) / scale
    return float(part), float(squared[edge].sum() / squared.sum())


def shader_runs(r: Renderer, t: float) -> float | None:
    """Main-pass fragment-shader invocations per output pixel (GL_ARB_pipeline_statistics_query),
    or None where the GL has no such query."""
    if "GL_ARB_pipeline_statistics_query" not in r.ctx.extensions:
        return None
    gen = gl_function("glGenQueries", ctypes.c_int, ctypes.POINTER(ctypes.c_uint))
    begin = gl_function("glBeginQuery", ctypes.c_uint, ctypes.c_uint)
    end = gl_function("glEndQuery", ctypes.c_uint)
    result = gl_function("glGetQueryObjectui64v", ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_uint64))
    query, count = ctypes.c_uint(), ctypes.c_uint64()
    gen(1, ctypes.byref(query))
    state = r.prepare(t)
    begin(GL_FRAGMENT_SHADER_INVOCATIONS, query.value)
    with r.main_pass.target():
        r.main_pass._draw_instances(state)  # the surface shader alone: no resolve pass
    end(GL_FRAGMENT_SHADER_INVOCATIONS)
    result(query.value, GL_QUERY_RESULT, ctypes.byref(count))
    return count.value / (r.settings.width * r.settings.height)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--frames", default="1")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    width, height, frames = args.width, args.height, [float(f) for f in args.frames.split(",")]
    scene_file = ROOT / "scenes" / "courtyard.usda"
    scene = renderer.load(scene_file)
    t0 = time.perf_counter()
    refs = {t: (ref.beauty, ref.edges) for t in frames
            for ref in [pixel_area_reference(scene_file, t, width, height)]}
    print(f"reference: {time.perf_counter() - t0:.0f} s", flush=True)
    ctx = create_context()  # one context for every renderer, so that their frames can interleave
    renderers: dict[str, Renderer] = {}
    skipped: dict[str, str] = {}
    for label, extra in SETTINGS.items():
        try:
            renderers[label] = Renderer(scene, RenderSettings(width, height, **extra), ctx, frames)
        except RenderError as exc:
            skipped[label] = exc.message
    wall: dict[str, list[float]] = {k: [] for k in renderers}
    cpu: dict[str, list[float]] = {k: [] for k in renderers}
    pixels: dict[str, dict[float, np.ndarray]] = {k: {} for k in renderers}
    for t in frames:
        for label, r in renderers.items():
            pixels[label][t] = r.frame(t)  # warm-up: shadow maps, caches, the rasterizer's shader variants
        for _ in range(args.repeats):  # settings interleaved, so that a busy machine slows them alike
            for label, r in renderers.items():
                w0, c0 = time.perf_counter(), time.process_time()
                r.frame(t)
                ctx.finish()
                wall[label].append((time.perf_counter() - w0) * 1e3)
                cpu[label].append((time.process_time() - c0) * 1e3)
    rows = []
    for label, r in renderers.items():
        rel = statistics.fmean(relative_rmse(pixels[label][t], refs[t][0]) for t in frames)
        parts = [edge_errors(pixels[label][t], *refs[t]) for t in frames]
        runs = shader_runs(r, frames[0])
        rows.append((label, statistics.median(wall[label]), statistics.median(cpu[label]), rel,
                     statistics.fmean(p[0] for p in parts), statistics.fmean(p[1] for p in parts), runs,
                     r.plan.antialiasing["target_bytes"]))
    base = rows[0]
    edge_share = statistics.fmean(float(refs[t][1].mean()) for t in frames)
    lines = ["## MSAA against supersampling (demo courtyard)", "",
             made_by("python benchmarks/msaa_bench.py" + (f" --width {width} --height {height}"
                                                           if (width, height) != (1280, 720) else ""),
                     (width, height), renderer_string(ctx)),
             f"Demo courtyard, frame{'s' if len(frames) > 1 else ''} {', '.join(f'{t:g}' for t in frames)}; "
             f"errors against the exact reference at {REFERENCE_SAMPLES}x{REFERENCE_SAMPLES} rays a pixel, "
             f"box-filtered; ms/frame the median of {args.repeats} renders after a warm-up, the settings "
             "interleaved (wall clock, and CPU time of all the process's threads). Geometry-edge pixels: "
             f"{100 * edge_share:.1f}% of the image (docs/antialiasing.md).", "",
             "| setting | ms/frame | CPU ms/frame | x 1x (CPU) | rel. RMSE | edge part of rel. RMSE | "
             "edge share of squared error | shader runs a pixel | main-pass targets |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, ms, cpu_ms, rel, part, share, runs, memory in rows:
        lines.append(f"| `{label}` | {ms:.0f} | {cpu_ms:.0f} | {cpu_ms / base[2]:.2f} | {100 * rel:.2f}% | "
                     f"{100 * part:.2f}% | {100 * share:.0f}% | {'-' if runs is None else f'{runs:.2f}'} | "
                     f"{memory / 2**20:.0f} MiB |")
    for label, why in skipped.items():
        lines.append(f"| `{label}` | not on this GL: {why} | | | | | | | |")
    msaa4 = next(row for row in rows if row[0] == "--msaa 4")
    lines += ["", f"`--msaa 4` against 1x: the edge part of the error x{msaa4[4] / base[4]:.2f} (the issue asks "
              f"for at most x0.5), the frame x{msaa4[2] / base[2]:.2f} in CPU time and x{msaa4[1] / base[1]:.2f} "
              "on the wall clock (it asks for at most x1.4)."]
    print("\n".join(lines))
    for r in renderers.values():
        r.release()
    if not args.no_write:
        write_section(ROOT / "docs" / "BENCHMARKS.md", "msaa", "\n".join(lines))


if __name__ == "__main__":
    main()
