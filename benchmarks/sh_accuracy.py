"""SH environment lighting: error against run time. Writes the SH section of docs/ACCURACY.md
(between <!-- sh:begin --> and <!-- sh:end -->) and docs/images/sh_accuracy.png
(run: python benchmarks/sh_accuracy.py).

Two scenes, rendered for real at 256 x 256 (albedo 1, k_s = 0, so irradiance = pi * radiance):
``sphere`` (a unit sphere seen from (0, 0, 4)) and ``plane+spheres`` (a ground plane and three
spheres seen from above). Each is lit by scenes/env/studio.exr, sky.exr and sun_sky.exr (with and
without luces:sh:extractSun) at SH orders 1..4, per pixel and per vertex. Against brute-force
irradiance of the full map (sh.brute_force_irradiance) at each pixel's *analytic* normal (the
pixel-centre ray meets the analytic plane or sphere) it measures

- rel. RMSE: RMS of E_render - E_true over the kept pixels and channels, over the RMS of E_true;
- max error: the largest |E_render - E_true| / E_true of any kept pixel and channel;
- floor: rel. RMSE of the render against what the SH series itself promises at that order
  (numpy sh.irradiance of the dome's coefficients plus the extracted sun), i.e. what facets,
  per-vertex interpolation and float32 cost on top of the truncation;
- ms/frame: median of light upload + main pass (+ the sun's shadow pass, which repeating frame 1
  re-renders every time) fenced by ctx.finish(), in rounds that interleave all configurations,
  against the same scene with a constant dome (no SH code compiled).

Kept pixels: sphere pixels whose normal is within 57 degrees of the view ray (beyond, the 64 x 32
facets' normals drift from the analytic ones), all plane pixels, and for sun_sky only pixels
outside the spheres' sun shadows and penumbrae (brute force knows no occlusion). Also timed: the one-time
projection (sh.project, and read + project of an EXR) against map size, cache off.
"""
from __future__ import annotations

import argparse
import datetime
import importlib.util
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import write_section  # noqa: E402
from renderer.lighting import envmap, sh  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.scene import DISTANT  # noqa: E402
from renderer.scene.camera import look_at  # noqa: E402
from renderer.scene.frame import frame_state  # noqa: E402

ACCURACY = ROOT / "docs" / "ACCURACY.md"
PLOT = ROOT / "docs" / "images" / "sh_accuracy.png"
ENV = ROOT / "scenes" / "env"
SIZE = 256
ORDERS = (1, 2, 3, 4)
FACING = 0.3  # kept sphere pixels: cos^2(normal, view ray) above this (57 degrees)
ENVIRONMENTS = {  # name: (map, extractSun)
    "studio": ("studio.exr", False),
    "sky": ("sky.exr", False),
    "sun_sky": ("sun_sky.exr", False),
    "sun_sky + extractSun": ("sun_sky.exr", True),
}


# -- scenes as .usda text --------------------------------------------------------------------------

@dataclass(frozen=True)
class Ball:
    centre: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Layout:
    """Spheres on an optional ground plane (y = 0, 20 m square), seen from ``eye``."""

    balls: tuple[Ball, ...]
    ground: bool
    eye: tuple[float, float, float]
    target: tuple[float, float, float]


SCENES = {
    "sphere": Layout((Ball((0.0, 0.0, 0.0), 1.0),), False, (0.0, 0.0, 4.0), (0.0, 0.0, 0.0)),
    "plane+spheres": Layout((Ball((-1.3, 0.5, 0.0), 0.5), Ball((0.0, 0.6, -0.4), 0.6), Ball((1.3, 0.5, 0.1), 0.5)),
                            True, (0.0, 2.6, 4.2), (0.0, 0.3, 0.0)),
}


def _matrix(m: np.ndarray) -> str:
    return "(" + ", ".join("(" + ", ".join(repr(float(v)) for v in row) + ")" for row in np.asarray(m).T) + ")"


def material_prim(path: str, diffuse=(1.0, 1.0, 1.0)) -> str:
    """A Lambertian UsdPreviewSurface (specular workflow, specularColor 0)."""
    colour = ", ".join(repr(float(c)) for c in diffuse)
    return f'''def Material "{path.strip('/')}"
{{
    token outputs:surface.connect = <{path}/S.outputs:surface>
    def Shader "S"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = ({colour})
        color3f inputs:specularColor = (0, 0, 0)
        int inputs:useSpecularWorkflow = 1
        token outputs:surface
    }}
}}
'''


def sphere_prim(path: str, ball: Ball, material: str = "/Mat") -> str:
    x, y, z = ball.centre
    return f'''def Sphere "{path.strip('/')}" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    double radius = {ball.radius!r}
    double3 xformOp:translate = ({x!r}, {y!r}, {z!r})
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = <{material}>
}}
'''


def ground_prim(material: str = "/Mat") -> str:
    return f'''def Mesh "Ground" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    point3f[] points = [(-10, 0, -10), (-10, 0, 10), (10, 0, 10), (10, 0, -10)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    rel material:binding = <{material}>
}}
'''


def camera_prim(eye, target, focal: float = 20.0) -> str:
    return f'''def Camera "Cam"
{{
    matrix4d xformOp:transform = {_matrix(look_at(eye, target))}
    uniform token[] xformOpOrder = ["xformOp:transform"]
    float focalLength = {focal!r}
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.01, 1000)
}}
'''


def dome_prim(*lines: str) -> str:
    body = "\n".join(f"    {line}" for line in lines)
    return f'def DomeLight "Dome"\n{{\n{body}\n}}\n'


def write_stage(path: Path, *prims: str) -> Path:
    path.write_text('#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n\n' + "\n".join(prims))
    return path


def layout_stage(path: Path, layout: Layout, *dome_lines: str) -> Path:
    prims = [material_prim("/Mat"), camera_prim(layout.eye, layout.target)]
    prims += [sphere_prim(f"/Ball{i}", b) for i, b in enumerate(layout.balls)]
    prims += [ground_prim()] if layout.ground else []
    return write_stage(path, *prims, dome_prim(*dome_lines))


# -- analytic geometry ----------------------------------------------------------------------------

def pixel_rays(view_projection: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Origin and unit direction of each pixel-centre ray, (H, W, 3), top row first."""
    inv = np.linalg.inv(view_projection)
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    xx, yy = np.meshgrid(x, y)

    def unproject(z: float) -> np.ndarray:
        clip = np.stack([xx, yy, np.full_like(xx, z), np.ones_like(xx)], axis=-1) @ inv.T
        return clip[..., :3] / clip[..., 3:]

    near = unproject(-1.0)
    d = unproject(1.0) - near
    return near, d / np.linalg.norm(d, axis=-1, keepdims=True)


def _sphere_hits(origin: np.ndarray, direction: np.ndarray, ball: Ball) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter of the first hit (inf on a miss) and cos^2 of the hit's angle to the ray."""
    oc = origin - np.asarray(ball.centre)
    b = np.sum(oc * direction, axis=-1)
    disc = b * b - (np.sum(oc * oc, axis=-1) - ball.radius ** 2)
    s = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc > 0) & (s > 1e-6), s, np.inf), disc / ball.radius ** 2


def analytic_hits(layout: Layout, origin: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World point, unit normal and kept-mask of each pixel (nearest analytic surface)."""
    best = np.full(origin.shape[:-1], np.inf)
    normal = np.zeros_like(origin)
    kept = np.zeros(origin.shape[:-1], dtype=bool)
    if layout.ground:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -origin[..., 1] / direction[..., 1]
        p = origin + s[..., None] * direction
        on = (s > 0) & (np.abs(p[..., 0]) < 10) & (np.abs(p[..., 2]) < 10)
        best = np.where(on, s, best)
        normal[on] = (0.0, 1.0, 0.0)
        kept |= on
    for ball in layout.balls:
        s, facing = _sphere_hits(origin, direction, ball)
        nearer = s < best
        best = np.where(nearer, s, best)
        p = origin + np.where(nearer, s, 0.0)[..., None] * direction
        normal[nearer] = (p[nearer] - np.asarray(ball.centre)) / ball.radius
        kept = np.where(nearer, facing > FACING, kept)
    points = origin + np.where(np.isfinite(best), best, 0.0)[..., None] * direction
    return points, normal, kept


def sun_shaded(layout: Layout, points: np.ndarray, normals: np.ndarray, towards_sun: np.ndarray,
               margin_degrees: float = 4.0, margin: float = 0.08) -> np.ndarray:
    """Points facing the sun whose direction to it passes within ``margin_degrees`` of a sphere
    grown by ``margin`` metres: the extracted sun's shadow and its penumbra (the 2.5 degree sun,
    plus the shadow map's texels and filter: about 2.5 cm texels over the 20 m ground)."""
    shaded = np.zeros(points.shape[:-1], dtype=bool)
    for ball in layout.balls:
        to_centre = np.asarray(ball.centre) - points
        distance = np.linalg.norm(to_centre, axis=-1)
        outline = np.arcsin(np.clip((ball.radius + margin) / np.maximum(distance, 1e-9), 0.0, 1.0))
        angle = np.arccos(np.clip(to_centre @ towards_sun / np.maximum(distance, 1e-9), -1.0, 1.0))
        shaded |= (distance > ball.radius * (1 + 1e-6)) & (angle < outline + math.radians(margin_degrees))
    return shaded & (normals @ towards_sun > 0)


# -- measuring ------------------------------------------------------------------------------------

def fenced_ms(renderers: list[Renderer], runs: int) -> list[float]:
    """Median ms of prepare (light/SH upload, shadow passes) + main pass, fenced by ctx.finish(),
    for each renderer. Rounds interleave the renderers, so load from other processes on shared
    CPUs falls on all configurations alike instead of on whichever ran at the time."""
    samples: list[list[float]] = [[] for _ in renderers]
    for i in range(runs + 2):
        for r, times in zip(renderers, samples):
            t0 = time.perf_counter()
            state = r.prepare(1.0)
            r.draw_main(state)
            r.ctx.finish()
            if i >= 2:  # two warm-up rounds
                times.append((time.perf_counter() - t0) * 1e3)
    return [statistics.median(times) for times in samples]


def promised_irradiance(scene, normals: np.ndarray) -> np.ndarray:
    """What the SH series (and the extracted sun) give at ``normals``, in numpy: the floor's reference."""
    out = np.zeros(normals.shape[:-1] + (3,))
    state = frame_state(scene, 1.0)
    for light, values in zip(scene.lights, state.lights):
        if light.dome is not None and light.dome.radiance_sh is not None:
            out += sh.irradiance(light.dome.radiance_sh, normals)
        elif light.kind == DISTANT:
            towards = np.asarray(values.transform)[:3, 2]
            out += np.maximum(normals @ towards, 0.0)[..., None] * values.emission.rgb
    return out


def errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    rmse = float(np.sqrt(np.mean((estimate - truth) ** 2)) / np.sqrt(np.mean(truth ** 2)))
    return rmse, float(np.max(np.abs(estimate - truth) / truth))


@dataclass
class Row:
    scene: str
    environment: str
    order: int
    per_vertex: bool
    rmse: float
    max_error: float
    floor: float
    ms: float
    pixels: int


def measure_scene(name: str, layout: Layout, ctx, folder: Path, runs: int) -> tuple[list[Row], float]:
    """All rows of one scene, and the ms/frame of its constant-dome (no SH) baseline."""
    rows: list[Row] = []
    renderers: list[Renderer] = []
    truths: dict[str, np.ndarray] = {}
    settings = dict(width=SIZE, height=SIZE)
    constant = layout_stage(folder / f"{name}-constant.usda", layout, "float inputs:intensity = 0.5")
    renderers.append(Renderer(renderer.load(constant), RenderSettings(**settings), ctx=ctx))
    for env, (file, extract) in ENVIRONMENTS.items():
        for order in ORDERS:
            lines = [f"asset inputs:texture:file = @{ENV / file}@", f"int luces:sh:order = {order}",
                     f"bool luces:sh:extractSun = {int(extract)}"]
            scene = renderer.load(layout_stage(folder / f"{name}-{file}-{order}-{extract}.usda", layout, *lines))
            for per_vertex in (False, True):
                r = Renderer(scene, RenderSettings(sh_per_vertex=per_vertex, **settings), ctx=ctx)
                image = r.frame(1.0)[..., :3].astype(np.float64)
                points, normals, kept = analytic_hits(layout, *pixel_rays(r.main_pass.view_projection, SIZE, SIZE))
                if file == "sun_sky.exr":
                    found, _ = sh.extract_sun(envmap.read_latlong(ENV / file))
                    kept &= ~sun_shaded(layout, points, normals, found.direction)
                if file not in truths:
                    truths[file] = sh.brute_force_irradiance(envmap.read_latlong(ENV / file), normals[kept])
                rendered = image[kept] * math.pi
                rmse, worst = errors(rendered, truths[file])
                floor, _ = errors(rendered, promised_irradiance(scene, normals[kept]))
                rows.append(Row(name, env, order, per_vertex, rmse, worst, floor, math.nan, int(kept.sum())))
                renderers.append(r)
    timings = fenced_ms(renderers, runs)
    for row, ms in zip(rows, timings[1:]):
        row.ms = ms
        print(f"{name:14s} {row.environment:22s} order {row.order} {'vertex' if row.per_vertex else 'pixel '} "
              f"rmse {row.rmse:8.3%} max {row.max_error:8.2%} floor {row.floor:7.3%} {ms:6.2f} ms", flush=True)
    for r in renderers:
        r.release()
    return rows, timings[0]


def _studio_map(width: int):
    spec = importlib.util.spec_from_file_location("make_envmaps", ROOT / "scenes" / "make_envmaps.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.studio(sh.latlong_directions(width // 2, width)), module.write


def projection_costs(folder: Path) -> list[tuple[int, int, float, float, float]]:
    """(width, height, ms order 2, ms order 4, ms read EXR + project order 2), medians, cache off."""
    out = []
    for width in (64, 128, 256, 512, 1024, 2048):
        pixels, write = _studio_map(width)
        path = folder / f"studio-{width}.exr"
        write(path, pixels)
        image = envmap.read_latlong(path)
        runs = 9 if width <= 512 else 5

        def median(fn) -> float:
            samples = []
            for _ in range(runs):
                t0 = time.perf_counter()
                fn()
                samples.append((time.perf_counter() - t0) * 1e3)
            return statistics.median(samples)

        out.append((width, width // 2, median(lambda: sh.project(image, 2)), median(lambda: sh.project(image, 4)),
                    median(lambda: sh.project(envmap.read_latlong(path), 2))))
        print(f"projection {width}x{width // 2}: {out[-1][2]:.2f} / {out[-1][3]:.2f} / {out[-1][4]:.2f} ms", flush=True)
    return out


# -- report ---------------------------------------------------------------------------------------

def section(rows: list[Row], baselines: dict[str, float], costs, gl: str, command: str) -> str:
    lines = ["## Spherical-harmonics environment lighting", "",
             f"Made by `{command}` on {datetime.date.today().isoformat()}, {platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} logical CPUs (shared), GL: `{gl}`. "
             "What is measured is in the script's docstring: rendered diffuse (irradiance = pi x radiance, "
             f"albedo 1) at {SIZE} x {SIZE} against brute-force irradiance of the full map at the same pixels' "
             "analytic normals; *floor* is the render against the SH series' own numpy value at that order "
             "(facets, per-vertex interpolation, float32); ms/frame is light/SH upload + main pass "
             "(+ the sun's shadow pass), median, fenced by `ctx.finish()`, llvmpipe timings (noisy: shared CPUs).",
             ""]
    for scene in SCENES:
        lines += [f"### `{scene}` (no-SH baseline with a constant dome: {baselines[scene]:.2f} ms/frame)", "",
                  "| environment | order | per pixel: rel. RMSE | max error | floor | ms/frame "
                  "| per vertex: rel. RMSE | max error | floor | ms/frame |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for env in ENVIRONMENTS:
            for order in ORDERS:
                pixel, vertex = (next(r for r in rows if (r.scene, r.environment, r.order, r.per_vertex)
                                      == (scene, env, order, pv)) for pv in (False, True))
                cells = [f"{r.rmse:.3%} | {r.max_error:.2%} | {r.floor:.3%} | {r.ms:.2f}" for r in (pixel, vertex)]
                lines.append(f"| {env} | {order} | {cells[0]} | {cells[1]} |")
        kept = {r.environment: r.pixels for r in rows if r.scene == scene}
        lines += ["", "Pixels compared: " + ", ".join(f"{env} {n}" for env, n in kept.items()) + ".", ""]
    lines += ["### One-time projection cost (cache off)", "",
              "| map | `sh.project` order 2 | order 4 | read EXR + project (order 2) |", "|---|---|---|---|"]
    lines += [f"| {w} x {h} | {a:.2f} ms | {b:.2f} ms | {c:.2f} ms |" for w, h, a, b, c in costs]
    lines += ["", "The projection is paid once per texture and order: `renderer.load` caches it on disk by content "
              "hash (`$LUCES_CACHE_DIR/sh`), so a re-render reads a 9 x 3 `.npy` instead.", "",
              "![SH error against order and run time](images/sh_accuracy.png)", ""]
    return "\n".join(lines)


def plot(rows: list[Row], costs) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    colours = dict(zip(ENVIRONMENTS, ("tab:orange", "tab:blue", "tab:red", "tab:green")))
    scene = "plane+spheres"
    for env, colour in colours.items():
        for pv, style in ((False, "-"), (True, "--")):
            sel = [r for r in rows if r.scene == scene and r.environment == env and r.per_vertex == pv]
            axes[0].plot([r.order for r in sel], [r.rmse for r in sel], style, color=colour, marker="o",
                         label=f"{env}, per {'vertex' if pv else 'pixel'}")
            axes[1].scatter([r.ms for r in sel], [r.rmse for r in sel], color=colour, marker="s" if pv else "o")
    axes[0].set(yscale="log", xlabel="SH order", ylabel="relative RMSE vs brute force", xticks=ORDERS,
                title=f"{scene}: error against SH order")
    axes[1].set(yscale="log", xlabel="ms/frame (llvmpipe, fenced)", ylabel="relative RMSE",
                title="error against run time (o pixel, s vertex)")
    w = [c[0] * c[1] for c in costs]
    for i, label in ((2, "project, order 2"), (3, "project, order 4"), (4, "read EXR + project")):
        axes[2].plot(w, [c[i] for c in costs], marker="o", label=label)
    axes[2].set(xscale="log", yscale="log", xlabel="map pixels", ylabel="ms (once per texture)",
                title="projection cost, cache off")
    axes[2].legend(fontsize=8)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=8)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    PLOT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(PLOT, dpi=110)
    print("wrote", PLOT)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21, help="timed frames per configuration (median)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/ untouched")
    args = parser.parse_args(argv)
    ctx = create_context()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["LUCES_CACHE_DIR"] = str(Path(tmp) / "cache")  # the user's cache stays untouched
        rows, baselines = [], {}
        for name, layout in SCENES.items():
            scene_rows, baselines[name] = measure_scene(name, layout, ctx, Path(tmp), args.runs)
            rows += scene_rows
        costs = projection_costs(Path(tmp))
    if not args.no_write:
        command = "python benchmarks/sh_accuracy.py" + (f" --runs {args.runs}" if args.runs != 21 else "")
        write_section(ACCURACY, "sh", section(rows, baselines, costs, renderer_string(ctx), command),
                      new_file="# Accuracy\n")
        print("wrote", ACCURACY)
        plot(rows, costs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
