"""Before/after error images of the demo's sun-shadow band (docs/cascades.md).

Renders scenes/courtyard.usda at frame 1, 1x, with the sun's shadow as one 1024 map
(luces:shadow:cascades = 1, the default before the plan chose) and as the plan chooses (the
default), compares each with the exact reference (renderer/reference/, point-sampled as a 1x
render samples) and writes |error| of the beauty (x GAIN of the reference's 99th percentile):
docs/images/cascades_error.png, the whole frames, one map above, the plan's below, and
docs/images/cascades_error_band.png, the band along the near spheres' shadows (CROP) at 3x; the
numbers go to docs/cascades.md.
Run: python docs/make_cascade_images.py [--width 1280 --height 720]
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.cascades_bench import error_sources, geometry_edges  # noqa: E402
from benchmarks.doc_sections import write_section  # noqa: E402
from benchmarks.shadow_quality import relative_rmse  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402
from renderer.reference import render as reference  # noqa: E402
from renderer.tools.tonemap import write_png  # noqa: E402

SCENE = ROOT / "scenes" / "courtyard.usda"
GAIN = 4.0
CROP = (0.62, 0.9, 0.35, 0.75)  # rows and columns (fractions of the frame): the nearest spheres' shadows
ZOOM = 3


def demo(cascades: int):
    scene = load_usd(SCENE)
    for light in scene.lights:
        if light.kind == "distant":
            light.shadow = replace(light.shadow, cascades=cascades)
    return scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    args = parser.parse_args()
    ref = reference(demo(0), 1.0, args.width, args.height)
    instance = np.full(args.width * args.height, -1)
    instance[ref.hits.pixels] = ref.hits.instance
    edges = geometry_edges(instance.reshape(args.height, args.width))
    scale = GAIN * 255.0 / max(float(np.percentile(ref.beauty[..., :3].max(axis=-1), 99)), 1e-9)
    whole, band, rows = [], [], []
    for label, cascades in (("one 1024 map (cascades 1)", 1), ("the plan's choice (the default)", 0)):
        renderer = Renderer(demo(cascades), RenderSettings(width=args.width, height=args.height, aovs=("shadow",)),
                            frames=[1.0])
        try:
            image = renderer.frame(1.0).astype(np.float64)
            sun = renderer.plan.shadowed[0]
            lights = [s.path for s in renderer.plan.shadowed]
        finally:
            renderer.release()
        error = np.clip(np.abs(image[..., :3] - ref.beauty[..., :3]).max(axis=-1) * scale, 0, 255)
        whole.append(error)
        r0, r1, c0, c1 = (int(f * n) for f, n in zip(CROP, (args.height,) * 2 + (args.width,) * 2))
        band.append(np.kron(error[r0:r1, c0:c1], np.ones((ZOOM, ZOOM))))
        shares = error_sources(image, ref.beauty, ref.visibility, edges, lights)
        rows.append(f"| {label} | {sun.cascades} x {sun.resolution} | {100 * relative_rmse(image, ref.beauty):.2f} % | "
                    f"{100 * shares['Sun']:.0f} % | {100 * shares['geometry edges']:.0f} % |")

    def stacked(panels: list[np.ndarray]) -> np.ndarray:
        gap = np.full((8, panels[0].shape[1]), 255.0)
        grey = np.concatenate([panels[0], gap, panels[1]], axis=0).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=-1)
    write_png(ROOT / "docs" / "images" / "cascades_error.png", stacked(whole))
    write_png(ROOT / "docs" / "images" / "cascades_error_band.png", stacked(band))
    body = "\n".join([
        f"Demo courtyard, frame 1, {args.width}x{args.height}, 1x, against the exact reference, point-sampled "
        "(`python docs/make_cascade_images.py`); the sun band's and the geometry edges' shares of the squared error "
        "as benchmarks/cascades_bench.py splits it:", "",
        "| sun shadow | sun tiles x texels | relative RMSE of the beauty | in the sun's band | at geometry edges |",
        "|---|---|---|---|---|", *rows, "",
        f"|error| of the beauty ({GAIN:g} x the reference's 99th percentile is white), one map above, the plan's "
        f"choice below; the band along the nearest spheres' sun shadows at {ZOOM}x:", "",
        "![|error| of the beauty: one map (top), the plan's choice (bottom)](images/cascades_error_band.png)", "",
        "![the whole frames: one map (top), the plan's choice (bottom)](images/cascades_error.png)"])
    write_section(ROOT / "docs" / "cascades.md", "cascade-images", body, must_exist=True)
    print(body)


if __name__ == "__main__":
    main()
