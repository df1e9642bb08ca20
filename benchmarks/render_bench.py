"""Times the demo scene and writes docs/BENCHMARKS.md (run: python benchmarks/render_bench.py).

Medians of >= 20 frames, every comparison measured in the same run on the same context:
main pass vs a trivial 4-light Lambert floor, the shipped surface model bound as a user file vs
built in, readback, EXR write, whole `luces render` frames/s (writing overlapped), shadow passes
per light type and size, shadows on vs off, and shadow-map reuse on vs off. GPU work is fenced with ctx.finish() so each timing covers its own pass.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

import moderngl
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import sections  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.gl.registry import ShaderRegistry  # noqa: E402
from renderer.io.exr import write_exr  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings, render_sequence  # noqa: E402
from renderer.resources import shaders_dir  # noqa: E402
from renderer.scene import Track  # noqa: E402
from renderer.usershaders.binding import ShaderBinding  # noqa: E402

SCENE = ROOT / "scenes" / "courtyard.usda"


def median_ms(fn: Callable[[], None], ctx: moderngl.Context, runs: int, warmup: int = 2,
              clock: Callable[[], float] = time.perf_counter) -> float:
    """Median ms of ``fn``; ``clock=time.process_time`` gives CPU time of all the process's threads
    (llvmpipe's rasterizer threads and OpenImageIO's encoder threads included)."""
    for _ in range(warmup):
        fn()
        ctx.finish()
    samples = []
    for _ in range(runs):
        t0 = clock()
        fn()
        ctx.finish()
        samples.append((clock() - t0) * 1e3)
    return statistics.median(samples)


def paired_ms(fns: list[Callable[[], None]], ctx: moderngl.Context, runs: int) -> list[float]:
    """Medians of several passes timed in turn (A B C A B C ...), so that load from other
    processes on a shared machine falls on all of them alike and their ratios stay honest."""
    for fn in fns:
        fn()
        ctx.finish()
    samples: list[list[float]] = [[] for _ in fns]
    for _ in range(runs):
        for fn, out in zip(fns, samples):
            t0 = time.perf_counter()
            fn()
            ctx.finish()
            out.append((time.perf_counter() - t0) * 1e3)
    return [statistics.median(s) for s in samples]


def without_shadows(scene):
    for light in scene.lights:
        light.shadow = replace(light.shadow, enable=Track.constant(False))
    return scene


class LambertFloor:
    """The same triangles drawn by benchmarks/shaders/floor_lambert.*: the cost floor of a main pass."""

    def __init__(self, r: Renderer) -> None:
        self.r = r
        registry = ShaderRegistry(r.ctx, folder=ROOT / "benchmarks" / "shaders")
        self.prog = registry.program("floor_lambert")
        self.vaos = [r.ctx.vertex_array(self.prog, [(m.buffers[0], "3f 3f", "in_position", "in_normal")],
                                        index_buffer=m.buffers[1], index_element_size=4) for m in r.geometry.meshes]
        self.prog["u_light_position"].write(np.array([[-6, 8, 6], [6, 8, 6], [5, 3, 0], [0, 10, 5]], "f4"))
        self.prog["u_light_intensity"].write(np.full((4, 3), 50.0, "f4"))
        self.prog["u_albedo"].value = (0.5, 0.5, 0.5)

    def draw(self, state) -> None:
        r = self.r
        self.prog["u_view_projection"].write(r.main_pass.main_view_projection.T.astype("f4").tobytes())
        with r.main_pass.target():
            r.ctx.enable(moderngl.CULL_FACE)
            for inst, data in zip(state.instances, r.scene.instances):
                self.prog["u_model"].write(np.asarray(inst.transform).T.astype("f4").tobytes())
                self.vaos[data.mesh].render(moderngl.TRIANGLES)


def bench(width: int, height: int, runs: int) -> list[str]:
    ctx = create_context()
    lines: list[str] = []
    frames = [float(f) for f in range(1, runs + 1)]

    # --- main pass, floor, readback, EXR write (shadows off) --------------------------------------
    r = Renderer(without_shadows(renderer.load(SCENE)), RenderSettings(width, height), ctx, frames)
    floor = LambertFloor(r)
    state = r.prepare(1.0)
    main, floor_ms = paired_ms([lambda: r.draw_main(state), lambda: floor.draw(state)], ctx, runs)
    r.prepare(1.0)
    r.draw_main(state)
    readback = median_ms(lambda: r.read_back(half=True), ctx, runs)  # as render_sequence reads for half EXRs
    pixels = r.read_back(half=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "frame.exr"
        def write_frame() -> None:
            write_exr(out, pixels, ["R", "G", "B", "A"], r.metadata(1.0))
        write = median_ms(write_frame, ctx, runs)
        write_cpu = median_ms(write_frame, ctx, runs, clock=time.process_time)
    whole = median_ms(lambda: r.frame(1.0, half=True), ctx, runs)
    whole_cpu = median_ms(lambda: r.frame(1.0, half=True), ctx, runs, clock=time.process_time)
    r.release()
    lines += ["## Main pass, shadows off (demo courtyard, 4 lights)", "",
              "| what | ms (median) |", "|---|---|",
              f"| main pass (Blinn-Phong, light block of 4) | {main:.1f} |",
              f"| floor: trivial 4-light Lambert, same triangles | {floor_ms:.1f} |",
              f"| ratio main / floor (target <= 1.5) | {main / floor_ms:.2f} |",
              f"| readback (RGBA, converted to half by the GL) | {readback:.1f} |",
              f"| EXR write (half pixels in, zip, metadata) | {write:.1f} |",
              f"| whole frame in memory (prepare + main + readback) | {whole:.1f} |", ""]

    # --- the shipped model as a user file: the contract's hook costs what the built-in pays ---------
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "blinn_phong_copy.glsl"  # its own text, so its own program (not the cached one)
        copy.write_text("// a user's copy of the built-in model\n" + (shaders_dir() / "models" / "blinn_phong.glsl").read_text())
        scene = without_shadows(renderer.load(SCENE))
        for material in scene.materials:
            material.shaders = {"surface": ShaderBinding("surface", copy.name, "benchmark", Path(tmp))}
        built_in = Renderer(without_shadows(renderer.load(SCENE)), RenderSettings(width, height), ctx, frames)
        bound = Renderer(scene, RenderSettings(width, height), ctx, frames)
        built_in_state, bound_state = built_in.prepare(1.0), bound.prepare(1.0)

        def built_in_main() -> None:
            built_in.main_pass.light_ubo.bind_to_uniform_block(0)  # each renderer's frame binds its own block
            built_in.draw_main(built_in_state)

        def bound_main() -> None:
            bound.main_pass.light_ubo.bind_to_uniform_block(0)
            bound.draw_main(bound_state)
        # Both orders, so that whichever of a pair runs second pays no more than the other.
        built_in_first, bound_second = paired_ms([built_in_main, bound_main], ctx, runs)
        bound_first, built_in_second = paired_ms([bound_main, built_in_main], ctx, runs)
        built_in_ms, bound_ms = (built_in_first + built_in_second) / 2, (bound_first + bound_second) / 2
        ratio = ((bound_second / built_in_first) * (bound_first / built_in_second)) ** 0.5
        assert bound.registry.compiles == built_in.registry.compiles + 1  # the copy is compiled on its own
        bound.release()
        built_in.release()
    lines += ["## The shipped surface model bound as a user file (docs/shaders.md)", "",
              "Every material of the demo bound to a copy of `shaders/models/blinn_phong.glsl` (its own program), "
              "against the built-in binding; timed in turn, frame by frame, in both orders (the ratio is the "
              "geometric mean of the two orders' ratios).", "",
              "| what | ms (median) |", "|---|---|",
              f"| main pass, built-in Blinn-Phong | {built_in_ms:.1f} |",
              f"| main pass, the same model as a user file | {bound_ms:.1f} |",
              f"| ratio user file / built-in (target <= 1.03) | {ratio:.3f} |", ""]

    # --- whole luces render with the background writer --------------------------------------------
    scene = without_shadows(renderer.load(SCENE))
    with tempfile.TemporaryDirectory() as tmp:
        result = render_sequence(scene, frames, str(Path(tmp) / "c.####.exr"), RenderSettings(width, height),
                                 show_progress=False, ctx=ctx)
    per_frame = (result.wall_seconds - result.setup_seconds) * 1e3 / len(frames)
    slower = max(whole, write)
    cores = os.cpu_count() or 1
    cpu_bound = max(slower, (whole_cpu + write_cpu) / cores)  # no schedule on these cores beats this
    lines += ["## Whole `render_sequence` to EXR (shadows off)", "",
              "| what | value |", "|---|---|",
              f"| frames | {len(frames)} |",
              f"| setup before the first frame (context, compile, upload) ms | {result.setup_seconds * 1e3:.0f} |",
              f"| wall ms per frame after setup | {per_frame:.1f} |",
              f"| frames/s | {1e3 / per_frame:.2f} |",
              f"| ratio wall / max(render, write) (target <= 1.1) | {per_frame / slower:.2f} |",
              f"| CPU ms per frame: render (all rasterizer threads) / EXR write | {whole_cpu:.0f} / {write_cpu:.0f} |",
              f"| lower bound on {cores} cores: max(render, write, CPU sum / cores) ms | {cpu_bound:.1f} |",
              f"| ratio wall / that bound | {per_frame / cpu_bound:.2f} |", ""]

    # --- shadows -----------------------------------------------------------------------------------
    lines += ["## Shadow passes (one light's depth pass into the atlas)", "",
              "| light | type | map size | ms per pass (median) |", "|---|---|---|---|"]
    for size in (512, 1024, 2048):
        r = Renderer(renderer.load(SCENE), RenderSettings(width, height, shadow_resolution=size), ctx, [1.0])
        state = r.frame_state(1.0)
        work = r.work_for(1.0)
        for shadowed in r.plan.shadowed:
            views = work.views[shadowed.index]
            light = state.lights[shadowed.index]

            def passes() -> None:
                for face, view in enumerate(views):
                    r.atlas.render_tile(shadowed.first_tile + face, view, lambda vp: r.shadow_pass.draw_casters(
                        vp, state, light.shadow.shadow_link), 1.0)
            kind = "cube (6 faces)" if shadowed.cube else ("ortho" if light.kind == "distant" else "spot")
            lines.append(f"| {shadowed.path} | {kind} | {size} | {median_ms(passes, ctx, runs):.1f} |")
        r.release()
    lines.append("")

    # The ratio's three terms are timed in turn (paired_ms), so that load from other processes
    # falls on all of them alike: the depth passes, the shadowless main pass, the whole frame.
    plain = Renderer(without_shadows(renderer.load(SCENE)), RenderSettings(width, height), ctx, frames)
    plain_state = plain.prepare(1.0)
    r = Renderer(renderer.load(SCENE), RenderSettings(width, height, shadow_reuse=False), ctx, frames)
    state = r.frame_state(1.0)
    work = r.work_for(1.0)

    def plain_main() -> None:
        plain.main_pass.light_ubo.bind_to_uniform_block(0)  # the shadowed renderer's frame binds its own block
        plain.draw_main(plain_state)

    depth_only, plain_ms, shadowed_frame = paired_ms(
        [lambda: r.shadow_pass.draw_shadows(work, state), plain_main, lambda: r.frame(1.0)], ctx, runs)
    r.prepare(1.0)
    shadowed_main = median_ms(lambda: r.draw_main(state), ctx, runs)
    r.release()
    plain.release()
    lines += ["## All four lights shadowed (defaults: one hardware PCF tap, 1024 maps)", "",
              "The first, second and fourth rows are timed in turn, frame by frame, for the ratio.", "",
              "| what | ms (median) |", "|---|---|",
              f"| depth-only passes, all maps | {depth_only:.1f} |",
              f"| shadowless main pass | {plain_ms:.1f} |",
              f"| main pass with shadow lookups | {shadowed_main:.1f} |",
              f"| whole frame, shadows re-rendered every frame | {shadowed_frame:.1f} |",
              f"| ratio frame / (depth passes + shadowless main) (target <= 1.3) | "
              f"{shadowed_frame / (depth_only + plain_ms):.2f} |", ""]

    # --- reuse on / off over the sequence ----------------------------------------------------------
    rows = []
    for reuse in (True, False):
        scene = renderer.load(SCENE)
        result = render_sequence(scene, frames, None, RenderSettings(width, height, shadow_reuse=reuse),
                                 show_progress=False, ctx=ctx)
        c = result.counters
        rows.append(f"| {'on' if reuse else 'off'} | {statistics.median(result.ms_per_frame):.1f} | "
                    f"{len(frames) / result.wall_seconds:.2f} | {c.shadow_passes} | {c.shadow_reuses} |")
    lines += [f"## Shadow-map reuse over frames 1..{len(frames)} (in memory, no EXR)", "",
              "| reuse | ms/frame (median) | frames/s | tiles drawn | maps reused |", "|---|---|---|---|---|",
              *rows, ""]
    return [f"GL renderer: `{renderer_string(ctx)}`", ""] + lines


def demo_arguments(description: str, runs: int) -> argparse.Namespace:
    """The options every demo-scene timing script takes: image size, runs, the file it writes."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--runs", type=int, default=runs)
    parser.add_argument("--output", default=str(ROOT / "docs" / "BENCHMARKS.md"))
    return parser.parse_args()


def main() -> None:
    args = demo_arguments(__doc__, runs=20)
    body = bench(args.width, args.height, args.runs)
    out = Path(args.output)
    kept = "".join(f"\n{block}\n" for block in sections(out.read_text() if out.exists() else "").values())
    header = ["# Benchmarks", "",
              f"Made by `python benchmarks/render_bench.py --width {args.width} --height {args.height} "
              f"--runs {args.runs}` on {datetime.date.today().isoformat()}.", "",
              f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
              f"{platform.platform()}.", "",
              "Timings are medians; every ratio compares numbers taken in the same run on the same GL context. "
              "The machines are shared, so absolute numbers move by tens of percent between runs.", ""]
    out.write_text("\n".join(header + body) + "\n" + kept)
    print("\n".join(body))


if __name__ == "__main__":
    main()
