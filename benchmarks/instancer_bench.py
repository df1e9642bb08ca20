"""Times the 10,000-instance scene; writes the instancer section of docs/BENCHMARKS.md (between
<!-- instancer:begin --> and <!-- instancer:end -->; run: python benchmarks/instancer_bench.py).

The scene: a PointInstancer of 100 x 100 cubes of 0.2 m on a 0.3 m grid over a ground plane,
under a slanted sun that casts shadows (one shadow tile, redrawn on every frame: shadow reuse
off), seen from above at an angle. It is
rendered drawn instanced (one call per pass for the cubes) and drawn one call per instance
(RenderSettings(instancing=False)), static, and with the instancer animated (positions sampled on
every frame, so the instance buffer is rewritten on each). Reports the setup, the first write of
the instance buffer (stacking the 10,000 evaluated matrices and uploading them), the frame-state
evaluation the two paths share, and the median ms per frame after the first.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import made_by, write_section  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402

DOCS = ROOT / "docs" / "BENCHMARKS.md"
SIDE = 100  # cubes per grid side


def points(offset: float) -> str:
    xz = np.stack(np.meshgrid(np.arange(SIDE), np.arange(SIDE)), -1).reshape(-1, 2) * 0.3 - (SIDE - 1) * 0.15
    return "[" + ", ".join(f"({x + offset:.3f}, 0.1, {z:.3f})" for x, z in xz) + "]"


def stage_text(frames: int, animated: bool) -> str:
    if animated:
        samples = ", ".join(f"{t}: {points(0.01 * t)}" for t in range(1, frames + 1))
        positions = f"point3f[] positions.timeSamples = {{ {samples} }}"
    else:
        positions = f"point3f[] positions = {points(0.0)}"
    return f'''#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
    startTimeCode = 1
    endTimeCode = {frames}
)
def Mesh "Ground"
{{
    point3f[] points = [(-20, 0, 20), (20, 0, 20), (20, 0, -20), (-20, 0, -20)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
}}
def PointInstancer "Cubes"
{{
    rel prototypes = [</Cubes/Protos/Cube>]
    int[] protoIndices = [{", ".join(["0"] * SIDE * SIDE)}]
    {positions}
    def Scope "Protos"
    {{
        def Cube "Cube"
        {{
            double size = 0.2
        }}
    }}
}}
def DistantLight "Sun"
{{
    float inputs:intensity = 3
    float inputs:angle = 0
    double3 xformOp:rotateXYZ = (-60, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}
def Camera "Cam"
{{
    float focalLength = 20
    double3 xformOp:translate = (0, 6, 6)
    double3 xformOp:rotateXYZ = (-45, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
'''


def run(path: Path, ctx, args, instancing: bool, animated: bool) -> dict:
    """Setup and per-frame times of one render of the scene at ``path``."""
    t0 = time.perf_counter()
    scene = load_usd(path)
    t1 = time.perf_counter()
    frames = [float(t) for t in range(1, args.frames + 2)] if animated else [1.0]
    settings = RenderSettings(width=args.width, height=args.height, instancing=instancing, shadow_reuse=False)
    renderer = Renderer(scene, settings, ctx=ctx, frames=frames)
    t2 = time.perf_counter()
    state = renderer.frame_state(1.0)
    t3 = time.perf_counter()
    renderer.geometry.batches(state, renderer.counters)  # the first write of the instance buffers
    ctx.finish()
    t4 = time.perf_counter()
    times, counters = [], {}
    for k in range(args.frames + 1):
        start = time.perf_counter()
        renderer.frame(frames[k] if animated else 1.0)
        ctx.finish()
        times.append((time.perf_counter() - start) * 1e3)
        counters = renderer.frame_counters
    renderer.release()
    return {"load": (t1 - t0) * 1e3, "setup": (t2 - t1) * 1e3, "state": (t3 - t2) * 1e3, "upload": (t4 - t3) * 1e3,
            "frame": statistics.median(times[1:]), "counters": counters}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--frames", type=int, default=5)
    parser.add_argument("--no-write", action="store_true", help="print, do not update docs/BENCHMARKS.md")
    args = parser.parse_args()
    ctx = create_context()
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for animated in (False, True):
            path = Path(folder) / f"instancer_{'animated' if animated else 'static'}.usda"
            path.write_text(stage_text(args.frames + 1, animated))
            for instancing in (True, False):
                results[animated, instancing] = run(path, ctx, args, instancing, animated)
    inst, plain = results[False, True], results[False, False]
    moving, moving_plain = results[True, True], results[True, False]

    def draws(r: dict) -> str:
        c = r["counters"]
        return f"{c['draw_calls']} ({c['instanced_draws']} instanced, {c['instances_drawn']} instances)"

    rows = [("instances (one cube prototype, 12 triangles) + ground", f"{SIDE * SIDE} + 1"),
            ("load (USD, instancer expanded) ms", f"{inst['load']:.0f}"),
            ("renderer setup (plan, compile, geometry) ms, instanced / per instance",
             f"{inst['setup']:.0f} / {plain['setup']:.0f}"),
            ("frame state (10,001 instances evaluated) ms", f"{inst['state']:.1f}"),
            ("instance buffer upload (stack 10,000 matrices, write 625 KiB) ms", f"{inst['upload']:.1f}"),
            ("draw calls per frame, instanced (main pass + 1 shadow tile)", draws(inst)),
            ("draw calls per frame, one per instance", draws(plain)),
            (f"static: ms per frame, instanced / one draw per instance (median of {args.frames})",
             f"{inst['frame']:.1f} / {plain['frame']:.1f}"),
            (f"animated: ms per frame, instanced (buffer rewritten) / one draw per instance "
             f"(median of {args.frames})", f"{moving['frame']:.1f} / {moving_plain['frame']:.1f}"),
            ("bytes uploaded per frame, static / animated (instanced)",
             f"{inst['counters']['bytes_uploaded']} / {moving['counters']['bytes_uploaded']}")]
    table = "\n".join(f"| {a} | {b} |" for a, b in rows)
    command = "python benchmarks/instancer_bench.py" + ("" if args.frames == 5 else f" --frames {args.frames}")
    body = (f"## PointInstancer: 10,000 cubes, instanced\n\n"
            f"{made_by(command, (args.width, args.height), renderer_string(ctx))}\n\n"
            f"| what | value |\n|---|---|\n{table}\n\nThe two paths share the scene's 10,001 expanded "
            "instances: the frame state and the shadow view read them all on every frame (the camera's "
            "clipping fit takes an instanced group as one box); the draws differ.\n")
    print(body)
    if not args.no_write:
        write_section(DOCS, "instancer", body)
    ctx.release()


if __name__ == "__main__":
    main()
