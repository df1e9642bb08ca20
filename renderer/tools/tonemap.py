"""Scene-linear pixels to 8-bit sRGB for people to look at: exposure, then a filmic curve or a clamp.

``srgb``: clamp to [0, 1] and apply the sRGB transfer function (IEC 61966-2-1).
``filmic``: John Hable's Uncharted 2 curve with its exposure bias 2 and white point 11.2,
``f(2x) / f(11.2)`` with ``f(x) = (x(Ax + CB) + DE) / (x(Ax + B) + DF) - E/F``
(A=0.15, B=0.50, C=0.10, D=0.20, E=0.02, F=0.30), then the sRGB transfer function. Highlights roll
off instead of clipping, so a preview of an HDR render keeps its bright lights readable.
NaN and inf pixels are drawn magenta so that they are seen, never hidden.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ..errors import RenderError, UsageError

CURVES = ("filmic", "srgb")
NONFINITE_COLOUR = (255, 0, 255)
_HABLE = dict(A=0.15, B=0.50, C=0.10, D=0.20, E=0.02, F=0.30)
_HABLE_BIAS, _HABLE_WHITE = 2.0, 11.2


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function of values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def _hable(x: np.ndarray) -> np.ndarray:
    A, B, C, D, E, F = (_HABLE[k] for k in "ABCDEF")
    return (x * (A * x + C * B) + D * E) / (x * (A * x + B) + D * F) - E / F


def filmic(linear: np.ndarray) -> np.ndarray:
    """Hable's curve, normalised so that ``_HABLE_WHITE / _HABLE_BIAS`` maps to 1."""
    x = np.clip(linear, 0.0, None) * _HABLE_BIAS
    return np.clip(_hable(x) / _hable(np.float64(_HABLE_WHITE)), 0.0, 1.0)


def to_display(rgb: np.ndarray, exposure: float = 0.0, curve: str = "filmic") -> np.ndarray:
    """H x W x 3 scene-linear floats -> H x W x 3 uint8 sRGB, scaled by 2^exposure first."""
    if curve not in CURVES:
        raise UsageError(f"unknown tone curve {curve!r}", hint=f"use one of {', '.join(CURVES)}")
    rgb = np.asarray(rgb, dtype=np.float64)
    bad = ~np.isfinite(rgb).all(axis=-1)
    scaled = np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0) * 2.0 ** exposure
    display = srgb_encode(filmic(scaled) if curve == "filmic" else scaled)
    out = np.round(display * 255.0).astype(np.uint8)
    out[bad] = NONFINITE_COLOUR
    return out


def rgb_of(pixels: np.ndarray, channels: tuple[str, ...]) -> np.ndarray:
    """R, G, B by name, or the first channel as grey when there is no colour (Z, a mask, an AOV)."""
    if all(c in channels for c in "RGB"):
        return pixels[..., [channels.index(c) for c in "RGB"]]
    return np.repeat(pixels[..., :1], 3, axis=-1)


def resize(pixels: np.ndarray, width: int, height: int | None = None) -> np.ndarray:
    """Float pixels filtered (box) to ``width`` x ``height`` (height kept in proportion if omitted)."""
    h, w = pixels.shape[:2]
    height = height or max(1, round(h * width / w))
    if (w, h) == (width, height):
        return pixels
    src = oiio.ImageBuf(np.ascontiguousarray(pixels, dtype=np.float32))
    dst = oiio.ImageBufAlgo.resize(src, filtername="box", roi=oiio.ROI(0, width, 0, height, 0, 1, 0, pixels.shape[2]))
    return np.asarray(dst.get_pixels(oiio.FLOAT)).reshape(height, width, pixels.shape[2])


def write_png(path: str | Path, image: np.ndarray) -> None:
    """An H x W x 3 (or 4) uint8 image as PNG (or any 8-bit format OIIO knows by the suffix)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise RenderError(f"no image writer for {path.suffix!r}", file=str(path), hint="write .png")
    spec = oiio.ImageSpec(image.shape[1], image.shape[0], image.shape[2], oiio.UINT8)
    if not (out.open(str(path), spec) and out.write_image(np.ascontiguousarray(image)) and out.close()):
        raise RenderError(f"cannot write image: {out.geterror()}", file=str(path),
                          hint="check that the folder is writable")
