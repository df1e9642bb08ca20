"""IES profiles (IESNA LM-63-1995 and -2002): parsed once, then one table both paths read.

A profile is parsed into its candela values on its own angles (type C photometry only), then
resampled, symmetry expanded, onto one regular grid: vertical angle 0..180 degrees by rows,
horizontal angle 0..360 by columns, ``GRID_STEP`` degrees apart. UsdLux ``shaping:ies:angleScale``
and ``shaping:ies:normalize`` are baked into that table (``IesProfile.table``), which the main
pass uploads as one layer of a texture array (shaders/include/ies.glsl) and the ray-cast
reference evaluates in numpy (``evaluate``) with the same bilinear weights, so the two agree to
float32 rounding. Where an authored angle lies on the grid (multiples of ``GRID_STEP``) the table
is the file's own bilinear interpolation, unchanged.

Angles in the light's frame (docs/ies.md): the vertical angle is measured from the light's -Z,
its emission axis (IES 0 degrees is the nadir of a downlight); the horizontal angle is
atan2(y, x) of the emission direction in the light's frame, 0 along +X and 90 along +Y
(counter-clockwise seen from above, as LM-63 type C counts it).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import SceneError

GRID_STEP = 0.5  # degrees between table rows and columns
V_GRID = np.linspace(0.0, 180.0, int(round(180.0 / GRID_STEP)) + 1)
H_GRID = np.linspace(0.0, 360.0, int(round(360.0 / GRID_STEP)) + 1)
TYPE_C, TYPE_B, TYPE_A = 1, 2, 3
# A profile whose vertical angles span at most this much covers a hemisphere: normalize divides
# by its mean over 2 pi sr, as hdEmbree's UsdLux reference (pxrIES.cpp; 90 degrees + 0.1 rad) does.
HEMISPHERE_SPAN = 90.0 + math.degrees(0.1)
_HINT = "fix the file or export it again as IESNA LM-63-2002 type C photometry"


@dataclass(frozen=True, eq=False)  # hashed by identity: the tables are cached per profile
class IesProfile:
    """One LM-63 file: candela values (multiplier and ballast factor applied) on its own angles.

    ``candela`` is (len(horizontal), len(vertical)); the horizontal angles say the symmetry: one
    angle (rotationally symmetric), 0..90 (quadrants), 0..180 (bilateral), 90..270 (bilateral
    about the 90-270 plane) or 0..360 (none)."""

    file: str
    version: str  # the header's year: "1995", "2002", ... ("1986": no header line)
    keywords: tuple[tuple[str, str], ...]
    vertical: np.ndarray
    horizontal: np.ndarray
    candela: np.ndarray
    lumens_per_lamp: float  # -1: absolute photometry

    @property
    def symmetry(self) -> str:
        h = self.horizontal
        if len(h) == 1:
            return "rotational"
        return {(0.0, 90.0): "quadrant", (0.0, 180.0): "bilateral", (90.0, 270.0): "bilateral 90-270",
                (0.0, 360.0): "none"}[(float(h[0]), float(h[-1]))]

    @property
    def peak(self) -> float:
        return float(np.max(self.candela))

    def describe(self) -> str:
        """One line for ``luces validate`` and ``luces inspect``."""
        symmetry = "no" if self.symmetry == "none" else self.symmetry
        return (f"{Path(self.file).name} (LM-63-{self.version}, {symmetry} symmetry, {len(self.vertical)} x "
                f"{len(self.horizontal)} angles, peak {self.peak:g} cd)")

    def grid(self) -> np.ndarray:
        """The profile on (V_GRID, H_GRID), symmetry expanded; 0 outside its vertical angles."""
        return _grid(self)

    def mean_intensity(self) -> float:
        """Its average candela over the sphere (over 2 pi sr where the vertical angles cover a
        hemisphere only): what ``shaping:ies:normalize`` divides by."""
        span = float(self.vertical[-1] - self.vertical[0])
        return integrate(self.grid()) / (2.0 * math.pi if span <= HEMISPHERE_SPAN else 4.0 * math.pi)

    def table(self, angle_scale: float = 0.0, normalize: bool = False) -> np.ndarray:
        """What multiplies the light's emission, as float32 (V_GRID, H_GRID): the profile with
        UsdLux ``angleScale`` applied to the vertical angle (``scaled_vertical``), divided by
        ``mean_intensity`` when ``normalize``."""
        return _table(self, float(angle_scale), bool(normalize))


def scaled_vertical(theta: np.ndarray, angle_scale: float) -> np.ndarray:
    """UsdLux ShapingAPI ``shaping:ies:angleScale`` (degrees in, degrees out): the vertical angle
    at which the profile is read for emission at ``theta`` off the light's -Z. Positive scales
    about 0 (theta / s), negative about 180 ((theta - 180) / -s + 180), 0 leaves it."""
    theta = np.asarray(theta, dtype=np.float64)
    if angle_scale > 0.0:
        return theta / angle_scale
    if angle_scale < 0.0:
        return (theta - 180.0) / -angle_scale + 180.0
    return theta


def integrate(grid: np.ndarray) -> float:
    """The integral over the sphere of a (V_GRID, H_GRID) table read bilinearly, exactly: the
    trapezoid rule across (linear in the horizontal angle), and across each row interval
    [a, b] the exact weights of a linear function times sin(theta)."""
    around = np.trapezoid(grid, np.radians(H_GRID), axis=1)
    a, b = np.radians(V_GRID[:-1]), np.radians(V_GRID[1:])
    width = b - a
    left = np.cos(a) + (np.sin(a) - np.sin(b)) / width
    right = -np.cos(b) + (np.sin(b) - np.sin(a)) / width
    return float(np.sum(around[:-1] * left + around[1:] * right))


def light_frame(transform: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A light's unit -Z (its emission axis) and the unit +X and +Y its horizontal angle is
    measured in: +X made orthogonal to the axis (a sheared transform), +Y = +Z x +X."""
    m = np.asarray(transform, dtype=np.float64)[:3, :3]
    axis = -m[:, 2] / np.linalg.norm(m[:, 2])
    x = m[:, 0] - np.dot(m[:, 0], axis) * axis
    x = x / np.linalg.norm(x)
    return axis, x, np.cross(-axis, x)


def evaluate(table: np.ndarray, cos_theta: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``table`` read bilinearly for emission directions given in the light's frame: the cosine
    to its -Z and the components along its +X and +Y; as shaders/include/ies.glsl reads it."""
    v = np.degrees(np.arccos(np.clip(cos_theta, -1.0, 1.0))) / GRID_STEP
    h = np.degrees(np.arctan2(y, x)) % 360.0 / GRID_STEP
    rows, cols = table.shape
    v0 = np.clip(np.floor(v).astype(np.int64), 0, rows - 2)
    h0 = np.clip(np.floor(h).astype(np.int64), 0, cols - 2)
    fv, fh = np.clip(v - v0, 0.0, 1.0), np.clip(h - h0, 0.0, 1.0)
    t = table.astype(np.float64)
    top = t[v0, h0] * (1.0 - fh) + t[v0, h0 + 1] * fh
    bottom = t[v0 + 1, h0] * (1.0 - fh) + t[v0 + 1, h0 + 1] * fh
    return top * (1.0 - fv) + bottom * fv


@lru_cache(maxsize=64)
def _grid(profile: IesProfile) -> np.ndarray:
    # Vertical first, each authored column onto the grid rows; then across the columns at each
    # grid column's angle folded back into the authored range (mirroring keeps it bilinear).
    columns = np.stack([np.interp(V_GRID, profile.vertical, c, left=0.0, right=0.0) for c in profile.candela])
    if len(profile.horizontal) == 1:
        return np.repeat(columns.T, len(H_GRID), axis=1)
    folded = _fold(H_GRID, profile.symmetry)
    h = profile.horizontal
    j = np.clip(np.searchsorted(h, folded, side="right") - 1, 0, len(h) - 2)
    f = np.clip((folded - h[j]) / (h[j + 1] - h[j]), 0.0, 1.0)
    return (columns[j] * (1.0 - f)[:, None] + columns[j + 1] * f[:, None]).T


def _fold(phi: np.ndarray, symmetry: str) -> np.ndarray:
    """Horizontal angles in 0..360 mapped into the range a symmetric profile authors."""
    if symmetry == "quadrant":
        half = np.where(phi <= 180.0, phi, 360.0 - phi)
        return np.where(half <= 90.0, half, 180.0 - half)
    if symmetry == "bilateral":
        return np.where(phi <= 180.0, phi, 360.0 - phi)
    if symmetry == "bilateral 90-270":
        return np.where(phi < 90.0, 180.0 - phi, np.where(phi > 270.0, 540.0 - phi, phi))
    return phi


@lru_cache(maxsize=64)
def _table(profile: IesProfile, angle_scale: float, normalize: bool) -> np.ndarray:
    grid = profile.grid()
    if angle_scale != 0.0:
        read_at = scaled_vertical(V_GRID, angle_scale)
        grid = np.stack([np.interp(read_at, V_GRID, column, left=0.0, right=0.0) for column in grid.T], axis=1)
    if normalize:
        mean = profile.mean_intensity()
        grid = grid / mean if mean > 0.0 else np.zeros_like(grid)
    return grid.astype(np.float32)


# -- parsing -------------------------------------------------------------------------------------
_HEADER = re.compile(r"^IESNA\s*:?\s*LM-63-(\d{4})|^IESNA(\d\d)\b", re.IGNORECASE)
_KEYWORD = re.compile(r"^\[([^\]]+)\]\s*(.*)$")


class _Numbers:
    """The whitespace- or comma-separated numbers after TILT=, each with its line number."""

    def __init__(self, file: str, lines: list[str], first: int) -> None:
        self.file = file
        self.tokens = [(tok, first + k + 1) for k, line in enumerate(lines[first:])
                       for tok in line.replace(",", " ").split()]
        self.at = 0

    @property
    def line(self) -> int:
        return self.tokens[min(self.at, len(self.tokens) - 1)][1] if self.tokens else 0

    def take(self, what: str, count: int | None = None) -> np.ndarray | float:
        n = 1 if count is None else count
        if self.at + n > len(self.tokens):
            raise SceneError(f"the file ends before {what} ({n} number{'s' if n != 1 else ''} expected, "
                             f"{len(self.tokens) - self.at} left)", file=self.file,
                             where=f"line {self.tokens[-1][1] if self.tokens else 1}", hint=_HINT)
        out = []
        for tok, line in self.tokens[self.at:self.at + n]:
            try:
                value = float(tok)
            except ValueError:
                raise SceneError(f"{tok!r} in {what} is not a number", file=self.file, where=f"line {line}",
                                 hint=_HINT) from None
            if not math.isfinite(value):
                raise SceneError(f"{what} holds {tok}, not a finite number", file=self.file, where=f"line {line}",
                                 hint=_HINT)
            out.append(value)
        self.at += n
        return out[0] if count is None else np.asarray(out)

    def fail(self, text: str, line: int | None = None, hint: str = _HINT) -> SceneError:
        return SceneError(text, file=self.file, where=f"line {line or self.line}", hint=hint)


def load(path: str | Path, used_by: str = "") -> IesProfile:
    """The profile in the LM-63 file at ``path``; a SceneError naming the file and line otherwise
    (its message starting with ``used_by``, the light whose profile it is)."""
    try:
        return _load(str(path))
    except SceneError as exc:
        if not used_by:
            raise
        raise SceneError(f"{used_by}'s IES profile: {exc.message}", file=exc.file, where=exc.where,
                         hint=exc.hint) from None


@lru_cache(maxsize=64)
def _load(path: str) -> IesProfile:
    try:
        text = Path(path).read_text(encoding="latin-1")
    except OSError as exc:
        raise SceneError(f"cannot read the IES profile: {exc.strerror or exc}", file=path,
                         hint="fix inputs:shaping:ies:file (a path relative to the scene file) or add the file")
    return parse(text, path)


def parse(text: str, file: str = "<ies>") -> IesProfile:
    """An LM-63 profile from its text (``file`` names it in errors)."""
    lines = text.splitlines()
    if not lines:
        raise SceneError("the IES profile is empty", file=file, where="line 1", hint=_HINT)
    header = _HEADER.match(lines[0].strip())
    version = "1986" if header is None else (header.group(1) or f"19{header.group(2)}")
    keywords = []
    tilt = None
    for k, line in enumerate(lines[0 if header is None else 1:], start=1 if header is None else 2):
        stripped = line.strip()
        if stripped.upper().startswith("TILT"):
            tilt = k
            break
        if m := _KEYWORD.match(stripped):
            keywords.append((m.group(1).strip().upper(), m.group(2).strip()))
    if tilt is None:
        raise SceneError("no TILT= line: this is not an IESNA LM-63 photometric file", file=file, where="line 1",
                         hint=_HINT)
    _, _, value = lines[tilt - 1].strip().partition("=")
    if value.strip().upper() != "NONE":
        raise SceneError(f"TILT={value.strip()} is not supported: Luces reads profiles without lamp-tilt "
                         "factors", file=file, where=f"line {tilt}",
                         hint="export the profile with TILT=NONE (the tilt factors apply to one mounting angle)")
    numbers = _Numbers(file, lines, tilt)
    lamps, lumens, multiplier = numbers.take("the number of lamps"), numbers.take("the lumens per lamp"), \
        numbers.take("the candela multiplier")
    count_line = numbers.line
    n_vertical, n_horizontal = numbers.take("the number of vertical angles"), \
        numbers.take("the number of horizontal angles")
    kind_line = numbers.line
    kind = numbers.take("the photometric type")
    numbers.take("the units type, width, length and height", 4)
    ballast, extra = numbers.take("the ballast factor"), numbers.take("the future-use field")
    numbers.take("the input watts")
    del lamps
    for n, what in ((n_vertical, "vertical"), (n_horizontal, "horizontal")):
        if n < 1 or not float(n).is_integer():
            raise numbers.fail(f"the number of {what} angles is {n:g}, not a count of 1 or more", count_line)
    if kind != TYPE_C:
        name = {TYPE_B: "B", TYPE_A: "A"}.get(int(kind) if float(kind).is_integer() else 0)
        text = f"type {name} photometry is not supported" if name else f"photometric type {kind:g} is not 1, 2 or 3"
        raise numbers.fail(f"{text}: Luces reads type C (1), the vertical-axis photometry of "
                           "architectural luminaires", kind_line,
                           hint="convert the profile to type C photometry")
    v_line = numbers.line
    vertical = numbers.take("the vertical angles", int(n_vertical))
    h_line = numbers.line
    horizontal = numbers.take("the horizontal angles", int(n_horizontal))
    c_line = numbers.line
    candela = numbers.take("the candela values", int(n_vertical) * int(n_horizontal)).reshape(
        int(n_horizontal), int(n_vertical))
    if numbers.at < len(numbers.tokens):
        raise numbers.fail(f"{len(numbers.tokens) - numbers.at} numbers follow the candela values "
                           f"({int(n_horizontal)} x {int(n_vertical)} expected)")
    _check_angles(numbers, vertical, "vertical", v_line, 0.0, 180.0)
    _check_angles(numbers, horizontal, "horizontal", h_line, 0.0, 360.0)
    ends = (float(horizontal[0]), float(horizontal[-1]))
    if len(horizontal) > 1 and ends not in ((0.0, 90.0), (0.0, 180.0), (90.0, 270.0), (0.0, 360.0)):
        raise numbers.fail(f"horizontal angles from {ends[0]:g} to {ends[1]:g}: type C profiles run 0 (one "
                           "angle), 0-90, 0-180, 90-270 or 0-360", h_line)
    if np.any(candela < 0.0):
        raise numbers.fail("a candela value is negative", c_line)
    factor = multiplier * ballast * (extra if version == "1995" else 1.0)
    if not factor >= 0.0:
        raise numbers.fail(f"the candela multiplier times the ballast factor is {factor:g}, negative", count_line)
    return IesProfile(file, version, tuple(keywords), vertical, horizontal, candela * factor, lumens)


def _check_angles(numbers: _Numbers, angles: np.ndarray, what: str, line: int, low: float, high: float) -> None:
    if np.any(np.diff(angles) <= 0.0):
        raise numbers.fail(f"the {what} angles do not increase", line)
    if angles[0] < low or angles[-1] > high:
        raise numbers.fail(f"the {what} angles run {angles[0]:g} to {angles[-1]:g}, outside {low:g}-{high:g}", line)
