"""The sun-shadow study of issue 20 on the demo at the size it renders (1280x720): what cascades,
the plan's choice of maps and contact shadows cost and what error each leaves. Writes the
'cascades' section of docs/BENCHMARKS.md (the cost) and the 'sun-shadow-study' section of
docs/ACCURACY.md (the error and where it comes from), from one run.

Run: python benchmarks/cascades_bench.py [--width 1280 --height 720]

Renders scenes/courtyard.usda with the sun's shadow as one 1024 map (``luces:shadow:cascades``
1, the default before the plan chose), 2, 3 and 4 cascades of 1024, the plan's choice (cascades
0, the default now), each with and without a 0.3 m contact march on every light where it says,
and at --supersample 2 (where the plan draws the sphere lights' shadows as PCSS, their taps shared
by a pixel's samples) and so with their shadows as PCF as before; the plan's choice at --msaa 4;
then the plan's choice at 1x with the lamp's shadow as PCSS and with all three sphere lights'
shadows as PCSS, and with the sphere lights as points (treatAsPoint: the scene as issue 20 measured it, before
they shaded as areas; measured against its own point reference, so no pixel-area column). Each
setting keeps its renderer; frames 2..4 (the sun turns and the lamp orbits: their maps are
redrawn each frame) are rendered in turn by every setting, three times over, so the load of a shared
machine falls on all alike; the median of the 9 is the frame time. Frame 1 is measured against the exact
reference: point-sampled (one ray through each pixel centre, as a 1x render samples) and
pixel-area (4 x 4 rays a pixel, box-filtered, for supersampled and MSAA renders). The squared
error is split by where it lies: at geometry edges (a pixel whose 3 x 3 neighbourhood sees
another object in the point reference), where a light's visibility differs from the reference's
by more than 0.02 (the sun's band, the spots', the lamp's; in that order), and the rest
(shading, SH).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import made_by, write_section  # noqa: E402
from benchmarks.reference_cache import pixel_area_reference  # noqa: E402
from benchmarks.shadow_quality import relative_rmse  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402
from renderer.reference import render as reference  # noqa: E402

SCENE = ROOT / "scenes" / "courtyard.usda"
CONTACT = 0.3  # m, on every light where a setting asks
TIMED_FRAMES = (2.0, 3.0, 4.0)
ROUNDS = 3  # the timed frames rendered this many times over: one frame's time on shared cores varies 2x
VISIBILITY_TOLERANCE = 0.02


SPHERE_LIGHTS = ("SpotLeft", "SpotRight", "Lamp")
LAMP_PCSS = (("Lamp", "pcss"),)
SPHERES_PCSS = tuple((name, "pcss") for name in SPHERE_LIGHTS)
SPHERES_PCF = tuple((name, "pcf") for name in SPHERE_LIGHTS)


@dataclass(frozen=True)
class Setting:
    label: str
    cascades: int  # the sun's luces:shadow:cascades (0: the plan chooses)
    contact: bool = False
    supersample: int = 1
    msaa: int = 1
    filters: tuple[tuple[str, str], ...] = ()  # (light prim name, luces:shadow:filter) authored over the scene's
    sphere_lights_as_points: bool = False  # treatAsPoint, as the issue measured (and its own reference)


SETTINGS = (Setting("one 1024 map (cascades 1)", 1), Setting("2 cascades", 2), Setting("3 cascades", 3),
            Setting("4 cascades", 4), Setting("the plan's choice (the default)", 0),
            Setting("one 1024 map + contact", 1, contact=True), Setting("the plan's choice + contact", 0, contact=True),
            Setting("one 1024 map, ss2", 1, supersample=2),
            Setting("the plan's choice, ss2 (sphere lights PCSS, shared taps)", 0, supersample=2),
            Setting("the plan's choice, ss2, sphere lights PCF", 0, supersample=2, filters=SPHERES_PCF),
            Setting("the plan's choice, msaa 4", 0, msaa=4),
            Setting("the plan's choice, the lamp's shadow PCSS", 0, filters=LAMP_PCSS),
            Setting("the plan's choice, sphere lights PCSS", 0, filters=SPHERES_PCSS),
            Setting("the plan's choice, sphere lights as points (as issue 20 measured)", 0, sphere_lights_as_points=True))


def demo(setting: Setting):
    scene = load_usd(SCENE)
    for light in scene.lights:
        if light.kind == "distant":
            light.shadow = replace(light.shadow, cascades=setting.cascades)
        if light.kind != "dome":
            light.shadow = replace(light.shadow, contact=CONTACT if setting.contact else 0.0)
        for name, filt in setting.filters:
            if Path(light.path).name == name:
                light.shadow = replace(light.shadow, filter=filt)
        if light.kind == "sphere" and setting.sphere_lights_as_points:
            light.treat_as_point = True
    return scene


def geometry_edges(instance: np.ndarray) -> np.ndarray:
    """Pixels whose 3 x 3 neighbourhood sees another object (or the background) than they do."""
    padded = np.pad(instance, 1, mode="edge")
    h, w = instance.shape
    edge = np.zeros(instance.shape, dtype=bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            edge |= padded[dy:dy + h, dx:dx + w] != instance
    return edge


def error_sources(image: np.ndarray, beauty: np.ndarray, visibility: dict[str, np.ndarray], edges: np.ndarray,
                  lights: list[str]) -> dict[str, float]:
    """Shares of the squared error: geometry edges, then each light's visibility band (in the
    order of ``lights``; AOV channel 4 + i), then the rest."""
    squared = np.sum((image[..., :3].astype(np.float64) - beauty[..., :3]) ** 2, axis=-1)
    total = max(float(squared.sum()), 1e-300)
    taken = edges.copy()
    out = {"geometry edges": float(squared[edges].sum()) / total}
    for i, path in enumerate(lights):
        truth = visibility[path]
        band = np.isfinite(truth) & (np.abs(image[..., 4 + i] - np.nan_to_num(truth)) > VISIBILITY_TOLERANCE) & ~taken
        out[Path(path).name] = float(squared[band].sum()) / total
        taken |= band
    out["rest"] = float(squared[~taken].sum()) / total
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    args = parser.parse_args()
    size = (args.width, args.height)
    ctx = create_context()
    point = reference(load_usd(SCENE), 1.0, *size)
    as_points = reference(demo(next(s for s in SETTINGS if s.sphere_lights_as_points)), 1.0, *size)
    instance = np.full(size[0] * size[1], -1)
    instance[point.hits.pixels] = point.hits.instance
    edges = geometry_edges(instance.reshape(size[1], size[0]))
    area = pixel_area_reference(SCENE, 1.0, *size)
    area_beauty, area_visibility = area.beauty, area.visibility
    renderers, first = {}, {}
    for s in SETTINGS:
        r = Renderer(demo(s), RenderSettings(width=size[0], height=size[1], supersample=s.supersample,
                                             msaa=s.msaa, aovs=("shadow",)), ctx=ctx, frames=[1.0, *TIMED_FRAMES])
        first[s] = r.frame(1.0).astype(np.float64)  # also compiles: not timed
        renderers[s] = r
    times = {s: [] for s in SETTINGS}
    for t in TIMED_FRAMES * ROUNDS:
        for s, r in renderers.items():
            start = time.perf_counter()
            r.frame(t)
            r.ctx.finish()
            times[s].append(1e3 * (time.perf_counter() - start))
    base = statistics.median(times[SETTINGS[0]])
    cost, accuracy = [], []
    for s, r in renderers.items():
        sun = r.plan.shadowed[0]
        views = r.plan.frames[0].views[sun.index]
        ms = statistics.median(times[s])
        lights = [light.path for light in r.plan.shadowed]
        own_point = as_points if s.sphere_lights_as_points else point
        area_sampled = s.supersample > 1 or s.msaa > 1
        ref_beauty, ref_vis = (area_beauty, area_visibility) if area_sampled else (own_point.beauty, own_point.visibility)
        shares = error_sources(first[s], ref_beauty, ref_vis, edges, lights)
        layout = f"{sun.cascades} x {sun.resolution}"
        texels = ", ".join(f"{100 * v.texel_world:.2f}" for v in views)
        cost.append(f"| {s.label} | {layout} | {texels} | {ms:.0f} | {ms / base:.2f} |")
        area_error = "—" if s.sphere_lights_as_points else f"{100 * relative_rmse(first[s], area_beauty):.2f} %"
        accuracy.append(f"| {s.label} | {layout} | {ms / base:.2f} | {100 * relative_rmse(first[s], own_point.beauty):.2f} % "
                        f"| {area_error} | "
                        + " | ".join(f"{100 * v:.0f} %" for v in shares.values()) + " |")
        print(cost[-1], accuracy[-1], sep="\n", flush=True)
        r.release()
    gl = renderer_string(ctx)
    ctx.release()
    command = f"python benchmarks/cascades_bench.py --width {size[0]} --height {size[1]}"
    provenance = made_by(command, size, gl)
    timing = (f"Frame time: the median of frames {', '.join(f'{t:g}' for t in TIMED_FRAMES)}, {ROUNDS} times over, each rendered by "
              "every setting in turn (the sun turns and the lamp orbits: their maps are redrawn every frame); "
              "x: against one 1024 map, the default before the plan chose, in the same run.")
    write_section(ROOT / "docs" / "BENCHMARKS.md", "cascades", "\n".join([
        "## Cascades and contact shadows (demo courtyard)", "", provenance, timing, "",
        "| sun shadow | sun tiles x texels | texel (cm) per tile, frame 1 | ms / frame | x |",
        "|---|---|---|---|---|", *cost]))
    names = list(shares)
    write_section(ROOT / "docs" / "ACCURACY.md", "sun-shadow-study", "\n".join([
        f"## The sun-shadow study (demo courtyard, {size[0]}x{size[1]})", "", provenance, timing,
        "Relative RMSE of frame 1's beauty against the exact reference, point-sampled (1 ray a pixel) and "
        "pixel-area (4 x 4 rays); where the squared error lies, against the point reference at 1x and the "
        f"area one supersampled or with MSAA: at geometry edges, then where a light's visibility is more than "
        f"{VISIBILITY_TOLERANCE} off the reference's, then the rest.", "",
        "| sun shadow | sun tiles x texels | x time | rel. RMSE, point | rel. RMSE, area | "
        + " | ".join(names) + " |", "|---" * (5 + len(names)) + "|", *accuracy]), new_file="# Accuracy\n")


if __name__ == "__main__":
    main()
