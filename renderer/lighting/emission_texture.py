"""A RectLight's ``inputs:texture:file``: the colour image its radiance is multiplied by.

The main pass lights with the image's mean colour (the exact emitted power, and the exact
irradiance wherever the image is uniform); the ray-cast reference samples the image at every
point of the rect, so ``luces quality`` and the tests measure what the mean leaves out.
UsdLux puts the image's (s, t) = (0, 0) at the rect's (+X, +Y) corner and (1, 1) at (-X, -Y);
t = 0 is the image's bottom row, as for UsdUVTexture.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .envmap import ImageUnreadable, bilinear, is_display_encoded, read_pixels, srgb_to_linear


@dataclass(frozen=True, eq=False)
class EmissionTexture:
    path: str
    pixels: np.ndarray  # (H, W, 3) linear RGB, top row first
    mean: np.ndarray  # (3,) the image's mean colour

    def at_rect(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(..., 3) colours at the rect's points (u, v) in [0, 1]^2 from its (-X, -Y) corner."""
        h, w = self.pixels.shape[:2]
        s, t = 1.0 - np.ravel(u), 1.0 - np.ravel(v)
        out = bilinear(self.pixels, s * w, (1.0 - t) * h, wrap=False)
        return out.reshape(*np.shape(u), 3)


@lru_cache(maxsize=32)
def load(path: str) -> EmissionTexture:
    """The image at ``path`` (``problem`` has said that it can be read)."""
    pixels, spec = read_pixels(Path(path), 3)
    rgb = pixels.astype(np.float64)
    if rgb.shape[2] < 3:
        rgb = np.repeat(rgb[..., :1], 3, axis=2)
    rgb = np.maximum(srgb_to_linear(rgb) if is_display_encoded(spec) else rgb, 0.0)
    return EmissionTexture(path, rgb, rgb.reshape(-1, 3).mean(axis=0))


def problem(path: str) -> str | None:
    """Why the image at ``path`` cannot light a rect ("not found", "cannot be read: ..."), or None."""
    if not Path(path).is_file():
        return "not found"
    try:
        texture = load(path)
    except ImageUnreadable as error:
        return str(error)
    return None if np.all(np.isfinite(texture.pixels)) else "holds NaN or inf pixels"
