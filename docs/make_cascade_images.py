"""Before/after error images of cascaded sun shadows on the demo (docs/cascades.md).

Renders scenes/courtyard.usda at frame 1 with the sun's shadow in one map (luces:shadow:cascades
= 1, the old default) and as the plan chooses (cascades), compares each with the exact reference
(renderer/reference/) and writes docs/images/cascades_error.png: |error| of the beauty, x8, one
map on the left, cascades on the right; and the numbers into docs/cascades.md.
Run: python docs/make_cascade_images.py [--width 640 --height 360]
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import write_section  # noqa: E402
from benchmarks.shadow_quality import relative_rmse  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402
from renderer.reference import render as reference  # noqa: E402
from renderer.tools.tonemap import write_png  # noqa: E402

SCENE = ROOT / "scenes" / "courtyard.usda"


def demo(cascades: int):
    scene = load_usd(SCENE)
    for light in scene.lights:
        if light.kind == "distant":
            light.shadow = replace(light.shadow, cascades=cascades)
    return scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=360)
    args = parser.parse_args()
    ref = reference(demo(0), 1.0, args.width, args.height)
    panels, rows = [], []
    for label, cascades in (("one map", 1), ("cascades (the plan's choice)", 0)):
        renderer = Renderer(demo(cascades), RenderSettings(width=args.width, height=args.height), frames=[1.0])
        try:
            image = renderer.frame(1.0)
            count = renderer.plan.shadowed[0].cascades
        finally:
            renderer.release()
        error = np.abs(image[..., :3] - ref.beauty[..., :3]).max(axis=-1)
        panels.append(np.clip(error * 8.0 / max(float(ref.beauty[..., :3].max()), 1e-9) * 255.0, 0, 255))
        rows.append(f"| {label} | {count} | {100 * relative_rmse(image, ref.beauty):.2f} % |")
    gap = np.full((args.height, 8), 255.0)
    strip = np.concatenate([panels[0], gap, panels[1]], axis=1).astype(np.uint8)
    write_png(ROOT / "docs" / "images" / "cascades_error.png", np.repeat(strip[..., None], 3, axis=-1))
    body = "\n".join([
        f"Demo courtyard, frame 1, {args.width}x{args.height}, 1x, against the exact reference "
        "(`python docs/make_cascade_images.py`):", "",
        "| sun shadow | maps | relative RMSE of the beauty |", "|---|---|---|", *rows, "",
        "![|error| x8 of the beauty: one map (left), cascades (right)](images/cascades_error.png)"])
    write_section(ROOT / "docs" / "cascades.md", "cascade-images", body, must_exist=True)
    print(body)


if __name__ == "__main__":
    main()
