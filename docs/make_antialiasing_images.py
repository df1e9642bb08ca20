"""Writes docs/images/antialiasing_edges.png: one crop of the demo at 1x, --msaa 4 and --supersample 2,
enlarged without filtering, for docs/antialiasing.md.

Run: python docs/make_antialiasing_images.py [--width 1280 --height 720]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402
from renderer.tools.tonemap import to_display, write_png  # noqa: E402

PANELS = (("1x", {}), ("--msaa 4", {"msaa": 4}), ("--supersample 2", {"supersample": 2}))
CROP = (96, 64)  # pixels of the render, each shown as ZOOM x ZOOM
ZOOM = 4


def busiest_window(a: np.ndarray, b: np.ndarray) -> tuple[int, int]:
    """(row, column) of the CROP-sized window where ``a`` and ``b`` differ most: the geometry edges."""
    diff = np.abs(a[..., :3] - b[..., :3]).sum(axis=-1)
    sums = np.pad(diff, ((1, 0), (1, 0))).cumsum(0).cumsum(1)
    w, h = CROP
    windows = sums[h:, w:] - sums[:-h, w:] - sums[h:, :-w] + sums[:-h, :-w]
    row, col = np.unravel_index(np.argmax(windows), windows.shape)
    return int(row), int(col)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    args = parser.parse_args()
    scene = load_usd(ROOT / "scenes" / "courtyard.usda")
    ctx = create_context()
    images = []
    for _, extra in PANELS:
        r = Renderer(scene, RenderSettings(args.width, args.height, half=False, **extra), ctx, [1.0])
        images.append(r.frame(1.0))
        r.release()
    row, col = busiest_window(images[0], images[1])
    w, h = CROP
    gap = np.full((h * ZOOM, 6, 3), 255, dtype=np.uint8)
    crops = [to_display(image[row:row + h, col:col + w, :3]).repeat(ZOOM, axis=0).repeat(ZOOM, axis=1)
             for image in images]
    strip = np.concatenate([part for crop in crops for part in (crop, gap)][:-1], axis=1)
    write_png(ROOT / "docs" / "images" / "antialiasing_edges.png", strip)
    print(f"crop at row {row}, column {col} of {args.width}x{args.height}: "
          + ", ".join(label for label, _ in PANELS))
    ctx.release()


if __name__ == "__main__":
    main()
