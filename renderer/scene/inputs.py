"""Every light, material and camera input Luces reads, declared once: one row per input.

A row names the input in USD and in the Scene / JSON scene, its type, default, unit, which light
kinds (or "material", "camera") have it, and its range: the same range as the JSON schema's
``$defs`` (tests/test_usd_validation.py checks that they agree). The JSON schema refuses values
outside the range; for USD the row decides: ``ERROR`` where the value has no meaning, ``CLAMP``
where UsdLux / UsdPreviewSurface give it one that Luces cannot render: then the value is clamped
into the range with a located warning (and values beyond ``usd_min``/``usd_max`` are errors still).
After loading, every Scene input lies in its row's range whichever format it came from.
A new input is one new row.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import SceneError
from .model import DISK, DISTANT, DOME, RECT, SPHERE
from .track import Track

ERROR, CLAMP = "error", "clamp"
FLOAT, COLOR, BOOL = "float", "color", "bool"

ALL_LIGHTS = frozenset({DISTANT, SPHERE, RECT, DISK, DOME})
SHAPED = frozenset({SPHERE, RECT, DISK})  # ShapingAPI: the kinds the JSON schema gives a cone
SHADOWED = ALL_LIGHTS - {DOME}
MATERIAL, CAMERA = frozenset({"material"}), frozenset({"camera"})


@dataclass(frozen=True)
class Range:
    """A JSON-schema number range: ``minimum`` (``exclusiveMinimum`` when ``open_min``), ``maximum``."""

    min: float | None = None
    max: float | None = None
    open_min: bool = False

    def problem(self, x: float) -> str | None:
        """Why ``x`` is outside, or None."""
        if self.min is not None and (x <= self.min if self.open_min else x < self.min):
            return f"not above {self.min:g}" if self.open_min else f"below {self.min:g}"
        if self.max is not None and x > self.max:
            return f"above {self.max:g}"
        return None

    def text(self) -> str:
        low = None if self.min is None else (f"above {self.min:g}" if self.open_min else f">= {self.min:g}")
        high = None if self.max is None else f"<= {self.max:g}"
        return " and ".join(p for p in (low, high) if p) or "that is finite"


ANY, NONNEG, POSITIVE, UNIT = Range(), Range(0.0), Range(0.0, open_min=True), Range(0.0, 1.0)
CONE_ANGLE, DISTANT_ANGLE, KELVIN = Range(0.0, 90.0), Range(0.0, 180.0), Range(1000.0, 40000.0)


@dataclass(frozen=True)
class Input:
    usd: str  # attribute name on the prim (material inputs: on the UsdPreviewSurface shader)
    field: str  # Scene attribute and JSON property ("shadow.color": the light's shadow object)
    type: str  # FLOAT, COLOR (three floats) or BOOL
    default: Any
    unit: str  # "m" values are converted with the stage's metersPerUnit
    applies: frozenset[str]
    range: Range
    beyond: str  # ERROR or CLAMP, for values outside ``range``
    why: str  # the reason for ``beyond``
    usd_min: float = -math.inf  # CLAMP rows: values below/above these are errors all the same
    usd_max: float = math.inf

    @property
    def scene_name(self) -> str:
        return self.field.rsplit(".", 1)[-1]


_NEGATIVE_LIGHT = ("UsdLux allows negative values (a light that removes energy); Luces' shadows and light "
                   "culling assume emission >= 0, so it uses 0")
_SIZE = "a negative size has no meaning (UsdLux and the JSON schema agree)"
_SPEC_RANGE = "UsdPreviewSurface documents 0..1 for this input; outside it the specular mapping has no meaning"

INPUTS: tuple[Input, ...] = (
    Input("inputs:intensity", "intensity", FLOAT, 1.0, "nits", ALL_LIGHTS, NONNEG, CLAMP, _NEGATIVE_LIGHT),
    Input("inputs:exposure", "exposure", FLOAT, 0.0, "stops", ALL_LIGHTS, ANY, ERROR,
          "any number of stops; overflow after radiometry is checked by renderer/scene/checks.py"),
    Input("inputs:color", "color", COLOR, (1.0, 1.0, 1.0), "", ALL_LIGHTS, NONNEG, CLAMP, _NEGATIVE_LIGHT),
    Input("inputs:enableColorTemperature", "enable_color_temperature", BOOL, False, "", ALL_LIGHTS, ANY, ERROR,
          "a switch"),
    Input("inputs:colorTemperature", "color_temperature", FLOAT, 6500.0, "K", ALL_LIGHTS, KELVIN, ERROR,
          "0 K or 1e9 K is a typo, not a colour: the blackbody table covers 1000..40000 K"),
    Input("inputs:diffuse", "diffuse", FLOAT, 1.0, "", ALL_LIGHTS, NONNEG, CLAMP,
          "UsdLux allows any multiplier; a negative lobe cannot be shadowed consistently, so Luces uses 0"),
    Input("inputs:specular", "specular", FLOAT, 1.0, "", ALL_LIGHTS, NONNEG, CLAMP,
          "UsdLux allows any multiplier; a negative lobe cannot be shadowed consistently, so Luces uses 0"),
    Input("inputs:radius", "radius", FLOAT, 0.5, "m", frozenset({SPHERE, DISK}), NONNEG, ERROR, _SIZE),
    Input("inputs:width", "width", FLOAT, 1.0, "m", frozenset({RECT}), NONNEG, ERROR, _SIZE),
    Input("inputs:height", "height", FLOAT, 1.0, "m", frozenset({RECT}), NONNEG, ERROR, _SIZE),
    Input("inputs:angle", "angle", FLOAT, 0.53, "deg", frozenset({DISTANT}), DISTANT_ANGLE, ERROR,
          "an apparent diameter outside 0..180 degrees is no cone of directions"),
    Input("inputs:shaping:cone:angle", "cone_angle", FLOAT, 90.0, "deg", SHAPED, CONE_ANGLE, CLAMP,
          "UsdLux allows up to 180 degrees; Luces' cone ends at 90 (a hemisphere), so wider is 90: no cone",
          usd_min=0.0, usd_max=180.0),
    Input("inputs:shaping:cone:softness", "cone_softness", FLOAT, 0.0, "", SHAPED, UNIT, CLAMP,
          "UsdLux gives no upper bound; renderers clamp softness to 0..1, and so does Luces", usd_min=0.0),
    Input("inputs:shaping:focus", "focus", FLOAT, 0.0, "", SHAPED, NONNEG, CLAMP,
          "UsdLux allows negative focus (a widening falloff) that Luces does not model, so it uses 0"),
    Input("inputs:shadow:enable", "shadow.enable", BOOL, True, "", SHADOWED, ANY, ERROR, "a switch"),
    Input("inputs:shadow:color", "shadow.color", COLOR, (0.0, 0.0, 0.0), "", SHADOWED, NONNEG, CLAMP,
          "UsdLux allows any colour; a negative shadow tint would add negative light, so Luces uses 0"),
    Input("inputs:shadow:distance", "shadow.distance", FLOAT, -1.0, "m", SHADOWED, ANY, ERROR,
          "negative means unlimited"),
    Input("inputs:shadow:falloff", "shadow.falloff", FLOAT, -1.0, "m", SHADOWED, ANY, ERROR, "negative means none"),
    Input("inputs:shadow:falloffGamma", "shadow.falloff_gamma", FLOAT, 1.0, "", SHADOWED, NONNEG, ERROR,
          "a negative exponent makes the falloff infinite near the light"),
    Input("inputs:diffuseColor", "diffuse_color", COLOR, (0.18, 0.18, 0.18), "", MATERIAL, NONNEG, CLAMP,
          "UsdPreviewSurface gives no bound; a negative albedo reflects negative light, so Luces uses 0"),
    Input("inputs:specularColor", "specular_color", COLOR, (0.0, 0.0, 0.0), "", MATERIAL, NONNEG, CLAMP,
          "UsdPreviewSurface gives no bound; a negative specular reflects negative light, so Luces uses 0"),
    Input("inputs:metallic", "metallic", FLOAT, 0.0, "", MATERIAL, UNIT, ERROR, _SPEC_RANGE),
    Input("inputs:roughness", "roughness", FLOAT, 0.5, "", MATERIAL, UNIT, ERROR, _SPEC_RANGE),
    Input("inputs:emissiveColor", "emissive_color", COLOR, (0.0, 0.0, 0.0), "", MATERIAL, NONNEG, CLAMP,
          "UsdPreviewSurface gives no bound; negative emission is not light, so Luces uses 0"),
    Input("inputs:opacity", "opacity", FLOAT, 1.0, "", MATERIAL, UNIT, ERROR, _SPEC_RANGE),
    Input("focalLength", "focal_length", FLOAT, 50.0, "mm", CAMERA, POSITIVE, ERROR,
          "a lens needs a positive focal length (0 divides by zero)"),
    Input("horizontalAperture", "horizontal_aperture", FLOAT, 20.955, "mm", CAMERA, POSITIVE, ERROR,
          "an empty film back shows nothing (0 divides by zero)"),
    Input("verticalAperture", "vertical_aperture", FLOAT, 15.2908, "mm", CAMERA, POSITIVE, ERROR,
          "an empty film back shows nothing (0 divides by zero)"),
)


def rows_for(applies: str) -> tuple[Input, ...]:
    """The rows of one light kind, or of "material" / "camera"."""
    return tuple(row for row in INPUTS if applies in row.applies)


def convert(row: Input, value: Any, mpu: float = 1.0) -> Any:
    """A USD value as the row's Python type (lengths in metres); TypeError when it is not one."""
    if row.type == BOOL:
        if isinstance(value, (bool, np.bool_)) or (isinstance(value, (int, np.integer)) and value in (0, 1)):
            return bool(value)
        raise TypeError("not a bool")
    scale = mpu if row.unit == "m" else 1.0
    if row.type == COLOR:
        return as_color(value)
    if not is_number(value):
        raise TypeError("not a number")
    return float(value) * scale


def as_color(value: Any) -> tuple[float, float, float]:
    """Three numbers as floats; TypeError for anything else (a string, two numbers, a bool)."""
    try:
        parts = [value[i] for i in range(len(value))] if not isinstance(value, str) else []
    except TypeError:
        parts = []
    if len(parts) != 3 or not all(is_number(p) for p in parts):
        raise TypeError("not a colour of three numbers")
    return (float(parts[0]), float(parts[1]), float(parts[2]))


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _show(value: np.ndarray) -> str:
    if value.ndim == 0:
        return f"{float(value):g}"
    return "(" + ", ".join(f"{float(v):g}" for v in value) + ")"


def check(row: Input, track: Track, *, file: str, where: str, animated: bool,
          warnings: list[str]) -> Track:
    """``track`` when every sample lies in the row's range; clamped into it (with one warning) for a
    CLAMP row whose values UsdLux allows; else a SceneError naming the first bad sample."""
    if row.type == BOOL or (row.range.min is None and row.range.max is None):
        return track
    values = np.asarray(track.values, dtype=np.float64)
    for time, value in zip(track.times, values):
        low, high = float(np.min(value)), float(np.max(value))
        reason = row.range.problem(low) or row.range.problem(high)
        if reason is None:
            continue
        at = f" at time {time:g}" if animated else ""
        text = f"attribute {row.usd} is {_show(value)}{at}, {reason}"
        if row.beyond == CLAMP:
            usd = Range(row.usd_min if math.isfinite(row.usd_min) else None,
                        row.usd_max if math.isfinite(row.usd_max) else None)
            beyond_usd = usd.problem(low) or usd.problem(high)
            if beyond_usd is None:
                warnings.append(f"{where}: {text}; {row.why}")
                lo = -math.inf if row.range.min is None else row.range.min
                hi = math.inf if row.range.max is None else row.range.max
                return Track(track.times, np.clip(values, lo, hi), track.interpolation)
            text = f"attribute {row.usd} is {_show(value)}{at}, {beyond_usd}"
            raise SceneError(text, file=file, where=where, hint=f"author a value {usd.text()}")
        raise SceneError(text, file=file, where=where, hint=f"{row.why}; author a value {row.range.text()}")
    return track
