"""Renders docs/images/sh-spheres.png: spheres lit only by SH environment lighting (run:
python docs/make_sh_images.py).

Four Lambertian spheres (albedo 0.8 white, red, green, blue) on a grey ground, rendered by Luces at
480 x 270 under four DomeLights: scenes/env/studio.exr, sky.exr, sun_sky.exr with
luces:sh:extractSun (the sun becomes a shadowed DistantLight) and the Grace Cathedral preset. The
background is the environment itself along each pixel's ray (the map, bilinear, or for the preset its
9-coefficient radiance), which Luces does not draw. Each panel is exposed so that its
median covered pixel maps to 0.25 before the filmic curve (renderer/tools/tonemap.py).
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.sh_accuracy import (Ball, camera_prim, dome_prim, ground_prim, material_prim, pixel_rays,  # noqa: E402
                                    sphere_prim, write_stage)
from renderer.lighting import envmap, sh  # noqa: E402
from renderer.gl.context import create_context  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.tools.tonemap import to_display  # noqa: E402

OUT = ROOT / "docs" / "images" / "sh-spheres.png"
ENV = ROOT / "scenes" / "env"
WIDTH, HEIGHT = 480, 270
ALBEDOS = ((0.8, 0.8, 0.8), (0.8, 0.2, 0.15), (0.2, 0.7, 0.25), (0.2, 0.3, 0.8))
PANELS = {  # title: DomeLight lines
    "studio.exr": [f"asset inputs:texture:file = @{ENV / 'studio.exr'}@"],
    "sky.exr": [f"asset inputs:texture:file = @{ENV / 'sky.exr'}@"],
    "sun_sky.exr + extractSun": [f"asset inputs:texture:file = @{ENV / 'sun_sky.exr'}@", "bool luces:sh:extractSun = 1"],
    "grace_cathedral preset": ['string luces:sh:preset = "grace_cathedral"'],
}


def stage(folder: Path, name: str, dome_lines: list[str]) -> Path:
    prims = [material_prim("/Floor", (0.5, 0.5, 0.5)), ground_prim("/Floor"),
             camera_prim((0.0, 1.6, 5.0), (0.0, 0.45, 0.0), focal=30.0)]
    for i, albedo in enumerate(ALBEDOS):
        prims += [material_prim(f"/Mat{i}", albedo),
                  sphere_prim(f"/Ball{i}", Ball((-1.95 + 1.3 * i, 0.55, 0.0), 0.55), f"/Mat{i}")]
    return write_stage(folder / f"{name}.usda", *prims, dome_prim(*dome_lines))


def latlong_lookup(image: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long map along ``directions`` (renderer/lighting/sh.py conventions: pixel
    centres at (i + 1/2, j + 1/2); columns wrap round, rows clamp at the poles)."""
    h, w = image.shape[:2]
    theta = np.arccos(np.clip(directions[..., 1], -1.0, 1.0))
    phi = np.arctan2(directions[..., 0], directions[..., 2])
    x = (math.pi - phi) / (2.0 * math.pi) * w - 0.5
    y = np.clip(theta / math.pi * h - 0.5, 0.0, h - 1.0)
    x0, y0 = np.floor(x).astype(int), np.minimum(np.floor(y).astype(int), h - 2)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    c0, c1 = x0 % w, (x0 + 1) % w
    top = image[y0, c0] * (1 - fx) + image[y0, c1] * fx
    bottom = image[y0 + 1, c0] * (1 - fx) + image[y0 + 1, c1] * fx
    return top * (1 - fy) + bottom * fy


def background(scene, directions: np.ndarray) -> np.ndarray:
    dome = next(light for light in scene.lights if light.dome is not None)
    if dome.dome.texture is not None:
        return latlong_lookup(envmap.read_latlong(dome.dome.texture), directions)
    return np.maximum(sh.evaluate(dome.dome.radiance_sh, directions), 0.0)


def panel(folder: Path, name: str, lines: list[str], ctx) -> np.ndarray:
    scene = renderer.load(stage(folder, name, lines))
    r = Renderer(scene, RenderSettings(width=WIDTH, height=HEIGHT), ctx=ctx)
    pixels = r.frame(1.0)
    r.release()
    covered = pixels[..., 3] > 0
    rgb = pixels[..., :3].astype(np.float64)
    _, directions = pixel_rays(r.main_pass.view_projection, WIDTH, HEIGHT)
    rgb[~covered] = background(scene, directions)[~covered]
    exposure = math.log2(0.25 / float(np.median(rgb[covered] @ sh.LUMA)))
    return to_display(rgb, exposure=exposure, curve="filmic")


def main() -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ctx = create_context()
    fig, axes = plt.subplots(2, 2, figsize=(9.6, 6.0))
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["LUCES_CACHE_DIR"] = str(Path(tmp) / "cache")
        for ax, (name, lines) in zip(axes.flat, PANELS.items()):
            ax.imshow(panel(Path(tmp), name.split()[0], lines, ctx))
            ax.set_title(name, fontsize=10)
            ax.axis("off")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=100)
    print("wrote", OUT)


if __name__ == "__main__":
    main()
