"""Reading environment images (DomeLight ``inputs:texture:file``) into linear lat-long arrays.

Why a module of its own: every image format is read through OpenImageIO, 8-bit and 16-bit files are
display-encoded and must be decoded to scene-linear radiance before any lighting maths, and bad
files must fail with a message that names them. The lat-long conventions are those of renderer/lighting/sh.py.

Maps of any shape and any ``inputs:texture:format`` are resampled to a 2:1 lat-long once, here
(``read_environment``), so everything after (SH projection, sun extraction, the reference) sees one
layout. The layouts, in the map's own frame (+Y up; "forward" is -Z, the lat-long's left edge, as in
Debevec's light probes; image x to the right is +X, image y up is +Y):

* ``latlong``: renderer/lighting/sh.py's convention, at any size (bilinear, wrapping in longitude).
* ``mirroredBall``: a chrome ball photographed orthographically from +Z: the image centre reflects
  +Z (back towards the camera), the rim -Z.
* ``angular``: the centre looks forward (-Z), the radius is the angle from it, linearly: the rim is
  +Z (180 degrees).
* ``cubeMapVerticalCross``: a 3:4 cross of square faces, seen from inside: +Y on top, then -X, -Z,
  +X, then -Y, then +Z at the bottom (upside down, as the unfolded cube puts it).
* ``automatic``: UsdLux says "from the file itself"; a file says nothing Luces can read, so its
  aspect ratio decides: 3:4 is a vertical cross, anything else lat-long (2:1 as it is, other sizes,
  1x1 included, resampled; a 1x1 map is a constant dome).

Non-finite pixels (NaN, inf) are **rejected**, not sanitised: a map with them is broken, and
replacing them by a guess would silently change the lighting.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ..errors import SceneError
from .sh import check_latlong, latlong_directions

_INTEGER_TYPES = {oiio.UINT8, oiio.INT8, oiio.UINT16, oiio.INT16}


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1), inverted: encoded [0, 1] to linear."""
    v = np.asarray(encoded, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def is_display_encoded(spec: oiio.ImageSpec) -> bool:
    """Integer pixels are sRGB-encoded unless the file says it is linear (OIIO 'oiio:ColorSpace')."""
    colorspace = spec.get_string_attribute("oiio:ColorSpace").lower()
    return spec.format.basetype in _INTEGER_TYPES and not colorspace.startswith(("lin", "raw"))


class ImageUnreadable(Exception):
    """OpenImageIO could not open or decode an image file; the text says which and why."""


def read_pixels(path: Path, max_channels: int) -> tuple[np.ndarray, oiio.ImageSpec]:
    """The file's pixels as stored (no transfer curve undone), float32 (H, W, <= max_channels),
    top row first, and its spec: the one OpenImageIO read of environment maps and textures."""
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise ImageUnreadable(f"cannot be read: {oiio.geterror()}")
    try:
        spec = image.spec()
        pixels = image.read_image(0, 0, 0, min(spec.nchannels, max_channels), "float")
        error = oiio.geterror() if pixels is None else ""
    finally:
        image.close()
    if pixels is None:
        raise ImageUnreadable(f"cannot be decoded: {error}")
    return np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, -1), spec


def read_image(path: str | Path, where: str | None = None) -> np.ndarray:
    """Any image OpenImageIO reads, as linear float64 RGB (H, W, 3); grey is replicated, alpha
    and extra channels are dropped."""
    name = str(path)
    if not Path(name).is_file():
        raise SceneError("environment map not found", file=name, where=where,
                         hint="check inputs:texture:file (relative paths resolve against the layer)")
    try:
        pixels, spec = read_pixels(Path(name), 3)
    except ImageUnreadable as problem:
        raise SceneError(f"environment map {problem}", file=name, where=where,
                         hint="use an EXR, HDR, PNG, JPEG or TIFF file (a truncated file cannot be decoded)") from None
    rgb = pixels.astype(np.float64)
    if rgb.shape[2] < 3:
        rgb = np.repeat(rgb[..., :1], 3, axis=2)
    return srgb_to_linear(rgb) if is_display_encoded(spec) else rgb


def read_latlong(path: str | Path, where: str | None = None) -> np.ndarray:
    """A lat-long environment map, linear RGB float64 (H, W, 3), checked as renderer.lighting.sh expects:
    2:1, at least 4x2 pixels, no NaN or inf (each a SceneError naming the file)."""
    return check_latlong(read_image(path, where), file=str(path), where=where)


FORMATS = ("automatic", "latlong", "mirroredBall", "angular", "cubeMapVerticalCross")
MAX_RESAMPLED_HEIGHT = 1024  # rows of a resampled map: far finer than SH order 4 or a sun needs

# The vertical cross's faces: (column, row) in the 3 x 4 grid, the face's outward axis, and the
# world directions of its image's right and down.
_CROSS = (
    ((1, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1)),  # +Y: its lower edge meets the front face
    ((0, 1), (-1, 0, 0), (0, 0, -1), (0, -1, 0)),  # -X
    ((1, 1), (0, 0, -1), (1, 0, 0), (0, -1, 0)),  # -Z, the front
    ((2, 1), (1, 0, 0), (0, 0, 1), (0, -1, 0)),  # +X
    ((1, 2), (0, -1, 0), (1, 0, 0), (0, 0, 1)),  # -Y: its upper edge meets the front face
    ((1, 3), (0, 0, 1), (1, 0, 0), (0, 1, 0)),  # +Z, the back, below -Y
)


@dataclass(frozen=True)
class DomeMap:
    """A dome's map as lat-long, with what was done to get it (for the load's report)."""

    latlong: np.ndarray  # (H, 2H, 3) linear RGB float64
    layout: str  # the layout it was read in (``automatic`` resolved)
    width: int  # of the file
    height: int

    @property
    def note(self) -> str | None:
        """What a person should know: an ``automatic`` map that is not 2:1 was guessed to be
        lat-long and stretched; None where the file's layout was plain."""
        if self.layout != "latlong" or self.width == 2 * self.height or self.width * self.height == 1:
            return None
        h, w = self.latlong.shape[:2]
        return (f"the map is {self.width}x{self.height}, not 2:1: read as lat-long and resampled to {w}x{h} "
                "(author inputs:texture:format if it is a mirroredBall, angular or cubeMapVerticalCross map)")


def layout(fmt: str, width: int, height: int) -> str:
    """The layout a ``width`` x ``height`` map of ``inputs:texture:format`` ``fmt`` is read in."""
    if fmt != "automatic":
        return fmt
    return "cubeMapVerticalCross" if 4 * width == 3 * height else "latlong"


def read_environment(path: str | Path, fmt: str = "automatic", where: str | None = None) -> DomeMap:
    """A dome map of any size and format as a checked 2:1 lat-long (renderer/lighting/sh.py's
    convention); a vertical cross whose size is not 3:4 is a SceneError naming the file."""
    image = read_image(path, where)
    h, w = image.shape[:2]
    chosen = layout(fmt, w, h)
    if chosen == "cubeMapVerticalCross" and (4 * w != 3 * h or w < 3):
        raise SceneError(f"a cubeMapVerticalCross map is 3:4 (three faces across, four down); this one is {w}x{h}",
                         file=str(path), where=where, hint="check inputs:texture:format, or the image")
    if chosen == "latlong" and w == 2 * h and h >= 2:
        latlong = image
    else:
        latlong = to_latlong(image, chosen)
    return DomeMap(check_latlong(latlong, file=str(path), where=where), chosen, w, h)


def resampled_height(image: np.ndarray, chosen: str) -> int:
    """Rows of the lat-long a map becomes: about its own detail, at least 2, at most the cap."""
    h, w = image.shape[:2]
    rows = {"latlong": max(h, math.ceil(w / 2)), "cubeMapVerticalCross": 2 * (w // 3)}.get(chosen, max(w, h))
    return int(min(max(rows, 2), MAX_RESAMPLED_HEIGHT))


def to_latlong(image: np.ndarray, chosen: str) -> np.ndarray:
    """``image`` in layout ``chosen`` (not ``automatic``) resampled to a 2:1 lat-long: each pixel
    centre's direction looked up bilinearly in the source."""
    rows = resampled_height(image, chosen)
    d = latlong_directions(rows, 2 * rows).reshape(-1, 3)
    h, w = image.shape[:2]
    if chosen == "latlong":
        phi = np.arctan2(d[:, 0], d[:, 2])
        theta = np.arccos(np.clip(d[:, 1], -1.0, 1.0))
        out = bilinear(image, (math.pi - phi) / (2 * math.pi) * w, theta / math.pi * h, wrap=True)
    elif chosen in ("mirroredBall", "angular"):
        side = np.hypot(d[:, 0], d[:, 1])
        if chosen == "mirroredBall":  # the normal that reflects the view ray (0, 0, -1) into d
            n = d + np.array([0.0, 0.0, 1.0])
            length = np.linalg.norm(n, axis=1)
            rim = length < 1e-9  # straight forward: the whole rim; any point of it
            n[rim] = (1.0, 0.0, 0.0)
            x, y = (n[:, 0] / np.where(rim, 1.0, length), n[:, 1] / np.where(rim, 1.0, length))
        else:  # the radius is the angle from forward (-Z) over pi
            r = np.arccos(np.clip(-d[:, 2], -1.0, 1.0)) / math.pi
            scale = np.where(side > 1e-12, r / np.maximum(side, 1e-12), 0.0)
            x, y = d[:, 0] * scale, d[:, 1] * scale
        out = bilinear(image, (x + 1.0) / 2.0 * w, (1.0 - y) / 2.0 * h, wrap=False)
    elif chosen == "cubeMapVerticalCross":
        out = _from_cross(image, d)
    else:
        raise ValueError(f"unknown layout {chosen!r}")
    return out.reshape(rows, 2 * rows, 3)


def _from_cross(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    f = image.shape[1] // 3
    out = np.zeros((len(d), 3))
    major = np.argmax(np.abs(d), axis=1)
    for (col, row), axis, right, down in _CROSS:
        a = np.asarray(axis, dtype=np.float64)
        k = int(np.argmax(np.abs(a)))
        mine = (major == k) & (d[:, k] * a[k] > 0)
        p = d[mine] / np.abs(d[mine, k])[:, None]  # on the face's plane, at distance 1
        s, t = p @ np.asarray(right, dtype=np.float64), p @ np.asarray(down, dtype=np.float64)
        face = image[row * f:(row + 1) * f, col * f:(col + 1) * f]
        out[mine] = bilinear(face, (s + 1.0) / 2.0 * f, (t + 1.0) / 2.0 * f, wrap=False)
    return out


def bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray, wrap: bool) -> np.ndarray:
    """Bilinear lookups at continuous pixel coordinates (pixel i covers [i, i + 1]); columns wrap
    (lat-long) or clamp, rows clamp."""
    h, w = image.shape[:2]
    x, y = x - 0.5, y - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    x1, y1 = x0 + 1, y0 + 1
    if wrap:
        x0, x1 = x0 % w, x1 % w
    else:
        x0, x1 = np.clip(x0, 0, w - 1), np.clip(x1, 0, w - 1)
    y0, y1 = np.clip(y0, 0, h - 1), np.clip(y1, 0, h - 1)
    return ((image[y0, x0] * (1 - fx) + image[y0, x1] * fx) * (1 - fy)
            + (image[y1, x0] * (1 - fx) + image[y1, x1] * fx) * fy)
