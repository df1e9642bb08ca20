"""Reading environment images (DomeLight ``inputs:texture:file``) into linear lat-long arrays.

Why a module of its own: every image format is read through OpenImageIO, 8-bit and 16-bit files are
display-encoded and must be decoded to scene-linear radiance before any lighting maths, and bad
files must fail with a message that names them. The lat-long conventions are those of renderer/lighting/sh.py.

Non-finite pixels (NaN, inf) are **rejected**, not sanitised: a map with them is broken, and
replacing them by a guess would silently change the lighting.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ..errors import SceneError
from .sh import check_latlong

_INTEGER_TYPES = {oiio.UINT8, oiio.INT8, oiio.UINT16, oiio.INT16}


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1), inverted: encoded [0, 1] to linear."""
    v = np.asarray(encoded, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _is_display_encoded(spec: oiio.ImageSpec) -> bool:
    """Integer pixels are sRGB-encoded unless the file says it is linear (OIIO 'oiio:ColorSpace')."""
    colorspace = spec.get_string_attribute("oiio:ColorSpace").lower()
    return spec.format.basetype in _INTEGER_TYPES and not colorspace.startswith(("lin", "raw"))


def read_image(path: str | Path, where: str | None = None) -> np.ndarray:
    """Any image OpenImageIO reads, as linear float64 RGB (H, W, 3); grey is replicated, alpha
    and extra channels are dropped."""
    name = str(path)
    if not Path(name).is_file():
        raise SceneError("environment map not found", file=name, where=where,
                         hint="check inputs:texture:file (relative paths resolve against the layer)")
    image = oiio.ImageInput.open(name)
    if image is None:
        raise SceneError(f"environment map cannot be read: {oiio.geterror()}", file=name, where=where,
                         hint="use an EXR, HDR, PNG, JPEG or TIFF file")
    try:
        spec = image.spec()
        pixels = image.read_image(0, 0, 0, min(spec.nchannels, 3), "float")
        error = oiio.geterror() if pixels is None else ""
    finally:
        image.close()
    if pixels is None:
        raise SceneError(f"environment map cannot be decoded: {error}", file=name, where=where,
                         hint="the file may be truncated")
    rgb = np.asarray(pixels, dtype=np.float64).reshape(spec.height, spec.width, -1)
    if rgb.shape[2] < 3:
        rgb = np.repeat(rgb[..., :1], 3, axis=2)
    return srgb_to_linear(rgb) if _is_display_encoded(spec) else rgb


def read_latlong(path: str | Path, where: str | None = None) -> np.ndarray:
    """A lat-long environment map, linear RGB float64 (H, W, 3), checked as renderer.lighting.sh expects:
    2:1, at least 4x2 pixels, no NaN or inf (each a SceneError naming the file)."""
    return check_latlong(read_image(path, where), file=str(path), where=where)
