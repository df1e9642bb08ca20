"""Writes the small procedural environment maps in scenes/env/ (run: python scenes/make_envmaps.py).

Three 256x128 lat-long maps (renderer/lighting/sh.py conventions: +Y up, centre column looks along +Z),
half-float RGB EXR with zip compression, made from closed forms so that no download is needed:

* ``sky.exr``    a smooth sky: ground (0.25, 0.22, 0.20) below, horizon (0.90, 0.95, 1.00) rising
                 to zenith (0.25, 0.45, 1.00) as y^2, blended across the horizon by smoothstep(+-0.15).
* ``sun_sky.exr`` the same sky with a sun disk of radius 2.5 degrees at elevation 40 degrees,
                 azimuth 30 degrees from +Z towards +X, radiance 1e4 x (1.00, 0.96, 0.90): 10^4
                 times the horizon.
* ``studio.exr`` a two-colour studio: warm (1.0, 0.75, 0.5) from +X, cool (0.35, 0.5, 1.0) from -X,
                 blended by smoothstep(+-0.3) in x, the floor darkened to 30%.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from renderer.lighting.sh import latlong_directions  # noqa: E402

WIDTH, HEIGHT = 256, 128
SUN_DIRECTION = np.array([math.cos(math.radians(40)) * math.sin(math.radians(30)), math.sin(math.radians(40)),
                          math.cos(math.radians(40)) * math.cos(math.radians(30))])
SUN_RADIUS_DEG = 2.5
SUN_RADIANCE = 1.0e4 * np.array([1.00, 0.96, 0.90])


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _mix(a, b, t: np.ndarray) -> np.ndarray:
    return np.asarray(a) + (np.asarray(b) - np.asarray(a)) * t[..., None]


def sky(d: np.ndarray) -> np.ndarray:
    y = d[..., 1]
    above = _mix((0.90, 0.95, 1.00), (0.25, 0.45, 1.00), y * y)
    return _mix((0.25, 0.22, 0.20), above, _smoothstep(-0.15, 0.15, y))


def sun_sky(d: np.ndarray) -> np.ndarray:
    inside = d @ SUN_DIRECTION >= math.cos(math.radians(SUN_RADIUS_DEG))
    return np.where(inside[..., None], SUN_RADIANCE, sky(d))


def studio(d: np.ndarray) -> np.ndarray:
    colour = _mix((0.35, 0.50, 1.00), (1.00, 0.75, 0.50), _smoothstep(-0.3, 0.3, d[..., 0]))
    return colour * (0.3 + 0.7 * _smoothstep(-0.5, 0.5, d[..., 1]))[..., None]


MAPS = {"sky.exr": sky, "sun_sky.exr": sun_sky, "studio.exr": studio}


def write(path: Path, rgb: np.ndarray) -> None:
    spec = oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, oiio.HALF)
    spec.attribute("compression", "zip")
    spec.attribute("luces:generator", "scenes/make_envmaps.py")
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec) or not out.write_image(rgb.astype(np.float32)):
        raise SystemExit(f"{path}: cannot write ({oiio.geterror()})")
    out.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "env")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    directions = latlong_directions(HEIGHT, WIDTH)
    for name, radiance in MAPS.items():
        write(args.out / name, radiance(directions))
        print(args.out / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
