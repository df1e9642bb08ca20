"""Every light, material and camera input Luces reads, declared once: one row per input.

A row names the input in USD and in the Scene / JSON scene, its type, default, unit, which light
kinds (or "material", "camera") have it, and its range: the same range as the JSON schema's
``$defs`` (tests/test_usd_validation.py checks that they agree). The JSON schema refuses values
outside the range; for USD the row decides: ``ERROR`` where the value has no meaning, ``CLAMP``
where UsdLux / UsdPreviewSurface give it one that Luces cannot render: then the value is clamped
into the range with a located warning (and values beyond ``usd_min``/``usd_max`` are errors still).
After loading, every Scene input lies in its row's range whichever format it came from.

Animated rows are Tracks in the Scene and may hold time samples in USD and keyframes in JSON;
the others (``animated=False``: switches and the ``luces:shadow:*`` settings) are plain values.

The rows drive the USD reader (renderer/io/usd.py), the USD writer (renderer/io/usd_write.py),
the JSON loader's inputs (renderer/io/json_scene.py), the shadow-settings check
(renderer/shadows/settings.py) and docs/inputs.md (docs/make_json_format.py). A new input is one
new row here, plus what no table can hold:
- the Scene field of that name, with the row's default (renderer/scene/model.py; a test checks
  that the defaults agree);
- the JSON schema property, with the row's range, in each object the row applies to
  (schemas/scene.schema.json, and schemas/job.schema.json for a light input a job may change;
  tests check that schema and table agree both ways);
- the code that uses the value (radiometry, the light block, the shaders);
- then ``python docs/make_json_format.py`` regenerates docs/inputs.md (a test fails until it does).
A light row's ``pre_2102`` name (the same without ``inputs:``, as UsdLux wrote light inputs before
21.02) is read where only it is authored, with one deprecation warning per stage.
A row whose USD name starts with ``inputs:shaping:`` or ``inputs:shadow:`` has its API schema
applied by the writer (``API_PREFIXES``); a ``luces:`` name is written as a custom attribute.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import SceneError
from ..limits import MAX_SHADOW_RESOLUTION
from .model import CYLINDER, DISK, DISTANT, DOME, RECT, SPHERE
from .track import Track

ERROR, CLAMP = "error", "clamp"
# The types are USD's value type names: the writer authors them, the reader converts from them.
FLOAT, DOUBLE, COLOR, BOOL, INT, TOKEN = "float", "double", "color3f", "bool", "int", "token"
ASSET = "asset"  # a file path (USD: an asset path, resolved against the layer that authors it)
API_PREFIXES = {"inputs:shaping:": "ShapingAPI", "inputs:shadow:": "ShadowAPI"}

ALL_LIGHTS = frozenset({DISTANT, SPHERE, RECT, DISK, CYLINDER, DOME})
SHAPED = frozenset({SPHERE, RECT, DISK, CYLINDER})  # ShapingAPI: the kinds the JSON schema gives a cone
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

    @property
    def bounded(self) -> bool:
        return self.min is not None or self.max is not None


ANY, NONNEG, POSITIVE, UNIT = Range(), Range(0.0), Range(0.0, open_min=True), Range(0.0, 1.0)
CONE_ANGLE, DISTANT_ANGLE, KELVIN = Range(0.0, 90.0), Range(0.0, 180.0), Range(1000.0, 40000.0)
SHADOW_RESOLUTION, SHADOW_KERNEL = Range(16.0, float(MAX_SHADOW_RESOLUTION)), Range(1.0, 8.0)
CASCADES = Range(0.0, 4.0)


@dataclass(frozen=True)
class Input:
    usd: str  # attribute name on the prim (material inputs: on the UsdPreviewSurface shader)
    field: str  # Scene attribute and JSON property ("shadow.color", "ies.file": the light's shadow, ies object)
    type: str  # FLOAT, DOUBLE, COLOR (three floats), BOOL, INT, TOKEN (one of ``choices``) or ASSET
    default: Any
    unit: str  # "m": positive values are converted with metersPerUnit; a negative one is a sentinel or an error
    applies: frozenset[str]
    range: Range
    beyond: str  # ERROR or CLAMP, for values outside ``range``
    why: str  # the reason for ``beyond``
    usd_min: float = -math.inf  # CLAMP rows: values below/above these are errors all the same
    usd_max: float = math.inf
    animated: bool = True  # False: a plain value in the Scene, one value in USD and JSON
    choices: tuple[str, ...] = ()  # TOKEN rows: the values it may take
    usd_type: str = ""  # where USD stores it as another type than ``type`` (a bool as an int)

    @property
    def scene_name(self) -> str:
        return self.field.rsplit(".", 1)[-1]

    @property
    def group(self) -> str:
        """The light's settings object the input lives in: "shadow" (ShadowSettings), "ies"
        (IesSettings), each an object of that name in JSON; "" for the light (or material) itself."""
        return self.field.split(".", 1)[0] if "." in self.field else ""

    @property
    def in_shadow(self) -> bool:
        """Whether the input lives in the light's shadow settings (``shadow`` in JSON)."""
        return self.group == "shadow"

    @property
    def value_type(self) -> str:
        """The USD value type the writer authors."""
        return self.usd_type or self.type

    @property
    def pre_2102(self) -> str | None:
        """The light input's name before UsdLux 21.02 added ``inputs:`` (``intensity``,
        ``shaping:cone:angle``), which older files still hold; None for rows that never had one."""
        return pre_2102_name(self.usd) if self.applies & ALL_LIGHTS else None

    @property
    def api(self) -> str | None:
        """The API schema the input belongs to, which the writer applies."""
        return next((api for prefix, api in API_PREFIXES.items() if self.usd.startswith(prefix)), None)

    def wanted(self) -> str:
        """What a valid value is, for hints: 'an integer >= 16 and <= 8192', 'one of hard, pcf'."""
        if self.type == TOKEN:
            return "one of " + ", ".join(self.choices)
        if self.type == BOOL:
            return "true or false"
        if self.type == ASSET:
            return "a file path"
        return f"{'an integer' if self.type == INT else 'a value'} {self.range.text()}"


_NEGATIVE_LIGHT = ("UsdLux allows negative values (a light that removes energy); Luces' shadows and light "
                   "culling assume emission >= 0, so it uses 0")
_LOBE = "UsdLux allows any multiplier; a negative lobe cannot be shadowed consistently, so Luces uses 0"
_FILM_BACK = "an empty film back shows nothing (0 divides by zero)"
_EXPOSURE = "a camera exposure factor; 0 would make the image black (an f-stop of 0 divides by zero)"
_WINDOW_SHIFT = "any finite shift of the film back is a window (same units as the apertures)"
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
          _LOBE),
    Input("inputs:specular", "specular", FLOAT, 1.0, "", ALL_LIGHTS, NONNEG, CLAMP,
          _LOBE),
    Input("inputs:normalize", "normalize", BOOL, False, "", ALL_LIGHTS, ANY, ERROR, "a switch", animated=False),
    Input("treatAsPoint", "treat_as_point", BOOL, False, "", frozenset({SPHERE}), ANY, ERROR,
          "a switch: keeps the radius for emission, drops it for shadows", animated=False),
    Input("treatAsLine", "treat_as_line", BOOL, False, "", frozenset({CYLINDER}), ANY, ERROR,
          "a switch: keeps the radius for emission, drops it for shadows", animated=False),
    Input("inputs:radius", "radius", FLOAT, 0.5, "m", frozenset({SPHERE, DISK, CYLINDER}), NONNEG, ERROR, _SIZE),
    Input("inputs:length", "length", FLOAT, 1.0, "m", frozenset({CYLINDER}), NONNEG, ERROR, _SIZE),
    Input("inputs:width", "width", FLOAT, 1.0, "m", frozenset({RECT}), NONNEG, ERROR, _SIZE),
    Input("inputs:height", "height", FLOAT, 1.0, "m", frozenset({RECT}), NONNEG, ERROR, _SIZE),
    Input("inputs:texture:file", "texture", ASSET, "", "", frozenset({RECT}), ANY, ERROR,
          "a colour image on the rect multiplying its radiance (renderer/lighting/emission_texture.py)",
          animated=False),
    Input("inputs:angle", "angle", FLOAT, 0.53, "deg", frozenset({DISTANT}), DISTANT_ANGLE, ERROR,
          "an apparent diameter outside 0..180 degrees is no cone of directions"),
    Input("inputs:shaping:cone:angle", "cone_angle", FLOAT, 90.0, "deg", SHAPED, CONE_ANGLE, CLAMP,
          "UsdLux allows up to 180 degrees; Luces' cone ends at 90 (a hemisphere), so wider is 90: no cone",
          usd_min=0.0, usd_max=180.0),
    Input("inputs:shaping:cone:softness", "cone_softness", FLOAT, 0.0, "", SHAPED, UNIT, CLAMP,
          "UsdLux gives no upper bound; renderers clamp softness to 0..1, and so does Luces", usd_min=0.0),
    Input("inputs:shaping:focus", "focus", FLOAT, 0.0, "", SHAPED, NONNEG, CLAMP,
          "UsdLux allows negative focus (a widening falloff) that Luces does not model, so it uses 0"),
    Input("inputs:shaping:ies:file", "ies.file", ASSET, "", "", SHAPED, ANY, ERROR,
          "an IESNA LM-63 photometric file, type C (renderer/lighting/ies.py; docs/ies.md)", animated=False),
    Input("inputs:shaping:ies:angleScale", "ies.angle_scale", FLOAT, 0.0, "", SHAPED, ANY, ERROR,
          "any finite scale of the profile's vertical angle: > 0 about 0 degrees, < 0 about 180, 0 none",
          animated=False),
    Input("inputs:shaping:ies:normalize", "ies.normalize", BOOL, False, "", SHAPED, ANY, ERROR,
          "a switch: divide the profile by its mean intensity", animated=False),
    Input("inputs:shadow:enable", "shadow.enable", BOOL, True, "", SHADOWED, ANY, ERROR, "a switch"),
    Input("inputs:shadow:color", "shadow.color", COLOR, (0.0, 0.0, 0.0), "", SHADOWED, NONNEG, CLAMP,
          "UsdLux allows any colour; a negative shadow tint would add negative light, so Luces uses 0"),
    Input("inputs:shadow:distance", "shadow.distance", FLOAT, -1.0, "m", SHADOWED, ANY, ERROR,
          "negative means unlimited"),
    Input("inputs:shadow:falloff", "shadow.falloff", FLOAT, -1.0, "m", SHADOWED, ANY, ERROR, "negative means none"),
    Input("inputs:shadow:falloffGamma", "shadow.falloff_gamma", FLOAT, 1.0, "", SHADOWED, NONNEG, ERROR,
          "a negative exponent makes the falloff infinite near the light"),
    Input("luces:shadow:resolution", "shadow.resolution", INT, 1024, "texels", SHADOWED, SHADOW_RESOLUTION, ERROR,
          "a shadow map of fewer than 16 texels a side shows nothing; the atlas texture holds at most "
          f"{MAX_SHADOW_RESOLUTION} (renderer/limits.py)", animated=False),
    Input("luces:shadow:bias", "shadow.bias", DOUBLE, 1.0, "", SHADOWED, NONNEG, ERROR,
          "a slope-scaled depth offset; a negative one pulls every surface into its own shadow", animated=False),
    Input("luces:shadow:normalOffset", "shadow.normal_offset", DOUBLE, 1.0, "texels", SHADOWED, NONNEG, ERROR,
          "lookups move along the normal, away from the surface; a negative offset moves them into it",
          animated=False),
    Input("luces:shadow:filter", "shadow.filter", TOKEN, "auto", "", SHADOWED, ANY, ERROR,
          "the filters the shaders have (their order is the shaders' FILTER_* codes); auto: the plan's "
          "choice (renderer/shadows/settings.py, drawn_filter)", animated=False,
          choices=("hard", "pcf", "pcss", "auto")),
    Input("luces:shadow:kernel", "shadow.kernel", INT, 1, "taps", SHADOWED, SHADOW_KERNEL, ERROR,
          "taps per axis of the PCF kernel: 2 (default) to 4 are typical, the shader unrolls at most 8; "
          "PCSS takes k times its 16 search and 32 compare taps",
          animated=False),
    Input("luces:shadow:cascades", "shadow.cascades", INT, 0, "maps", frozenset({DISTANT}), CASCADES, ERROR,
          "maps along the view depth, 1 to 4; 0 (the default) lets the plan choose the count and their size, "
          "up to 4x luces:shadow:resolution, for texels no larger than pixels (docs/cascades.md)", animated=False),
    Input("luces:shadow:cascadeSplitLambda", "shadow.cascade_split_lambda", DOUBLE, 0.75, "", frozenset({DISTANT}),
          UNIT, ERROR, "the blend of logarithmic (1) and uniform (0) cascade splits; outside 0..1 a split "
                       "falls outside the view", animated=False),
    Input("luces:shadow:contact", "shadow.contact", DOUBLE, 0.0, "m", SHADOWED, NONNEG, ERROR,
          "the length of the screen-space contact-shadow march towards the light (0: off); a negative "
          "length marches away from it", animated=False),
    Input("inputs:diffuseColor", "diffuse_color", COLOR, (0.18, 0.18, 0.18), "", MATERIAL, NONNEG, CLAMP,
          "UsdPreviewSurface gives no bound; a negative albedo reflects negative light, so Luces uses 0"),
    Input("inputs:specularColor", "specular_color", COLOR, (0.0, 0.0, 0.0), "", MATERIAL, NONNEG, CLAMP,
          "UsdPreviewSurface gives no bound; a negative specular reflects negative light, so Luces uses 0"),
    Input("inputs:useSpecularWorkflow", "use_specular_workflow", BOOL, False, "", MATERIAL, ANY, ERROR,
          "a switch (UsdPreviewSurface stores it as an int, 0 or 1)", animated=False, usd_type=INT),
    Input("inputs:metallic", "metallic", FLOAT, 0.0, "", MATERIAL, UNIT, ERROR, _SPEC_RANGE),
    Input("inputs:roughness", "roughness", FLOAT, 0.5, "", MATERIAL, UNIT, ERROR, _SPEC_RANGE),
    Input("inputs:emissiveColor", "emissive_color", COLOR, (0.0, 0.0, 0.0), "", MATERIAL, NONNEG, CLAMP,
          "UsdPreviewSurface gives no bound; negative emission is not light, so Luces uses 0"),
    Input("inputs:opacity", "opacity", FLOAT, 1.0, "", MATERIAL, UNIT, ERROR, _SPEC_RANGE),
    Input("focalLength", "focal_length", FLOAT, 50.0, "mm", CAMERA, POSITIVE, ERROR,
          "a lens needs a positive focal length (0 divides by zero)"),
    Input("horizontalAperture", "horizontal_aperture", FLOAT, 20.955, "mm", CAMERA, POSITIVE, ERROR,
          _FILM_BACK),
    Input("verticalAperture", "vertical_aperture", FLOAT, 15.2908, "mm", CAMERA, POSITIVE, ERROR,
          _FILM_BACK),
    Input("horizontalApertureOffset", "horizontal_aperture_offset", FLOAT, 0.0, "mm", CAMERA, ANY, ERROR,
          _WINDOW_SHIFT),
    Input("verticalApertureOffset", "vertical_aperture_offset", FLOAT, 0.0, "mm", CAMERA, ANY, ERROR,
          _WINDOW_SHIFT),
    Input("projection", "projection", TOKEN, "perspective", "", CAMERA, ANY, ERROR,
          "UsdGeom.Camera has these two projections", animated=False, choices=("perspective", "orthographic")),
    # Exposure (UsdGeomCamera, 23.11 on): the image is scaled by ComputeLinearExposureScale,
    # time * iso * 2^exposure * responsivity / (100 * fStop^2) (renderer/scene/frame.py)
    Input("exposure", "exposure", FLOAT, 0.0, "", CAMERA, ANY, ERROR, "stops: any finite value"),
    Input("exposure:iso", "exposure_iso", FLOAT, 100.0, "", CAMERA, POSITIVE, ERROR, _EXPOSURE),
    Input("exposure:time", "exposure_time", FLOAT, 1.0, "", CAMERA, POSITIVE, ERROR, _EXPOSURE),
    Input("exposure:fStop", "exposure_f_stop", FLOAT, 1.0, "", CAMERA, POSITIVE, ERROR, _EXPOSURE),
    Input("exposure:responsivity", "exposure_responsivity", FLOAT, 1.0, "", CAMERA, POSITIVE, ERROR, _EXPOSURE),
)


def pre_2102_name(usd: str) -> str | None:
    """A UsdLux light input's pre-21.02 name: the same without ``inputs:`` (UsdLux 21.02 made light
    inputs connectable by adding the prefix, and renamed nothing else); None for other names."""
    return usd.removeprefix("inputs:") if usd.startswith("inputs:") else None


def rows_for(applies: str) -> tuple[Input, ...]:
    """The rows of one light kind, or of "material" / "camera"."""
    return tuple(row for row in INPUTS if applies in row.applies)


def by_usd(usd: str) -> Input:
    """The row of one USD name."""
    return next(r for r in INPUTS if r.usd == usd)


def convert(row: Input, value: Any, mpu: float = 1.0) -> Any:
    """A USD or JSON value as the row's Python type (lengths in metres); TypeError when it is not one.

    Negative lengths keep their value: ShadowAPI's -1 means "none" in any unit, and a negative size
    is refused showing what was authored."""
    if row.type == BOOL:
        if isinstance(value, (bool, np.bool_)) or (isinstance(value, (int, np.integer)) and value in (0, 1)):
            return bool(value)
        raise TypeError("not a bool")
    if row.type == TOKEN:
        if isinstance(value, str):
            return value
        raise TypeError("not a token")
    if row.type == ASSET:
        path = getattr(value, "path", value)  # a USD Sdf.AssetPath, or a JSON string
        if isinstance(path, str):
            return path
        raise TypeError("not a file path")
    if row.type == COLOR:
        return as_color(value)
    if row.type == INT:
        if is_number(value) and float(value).is_integer():
            return int(value)
        raise TypeError("not an integer")
    if not is_number(value):
        raise TypeError("not a number")
    return float(value) * (mpu if row.unit == "m" and value > 0 else 1.0)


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
    if row.type == BOOL or not row.range.bounded:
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
        raise SceneError(text, file=file, where=where, hint=f"{row.why}; author {row.wanted()}")
    return track


def check_setting(row: Input, value: Any, *, file: str | None, where: str, mpu: float = 1.0) -> Any:
    """The value of a row that is not animated, as the row's type, when it is one, finite, in the
    range and one of the choices; else a SceneError saying which."""
    try:
        typed = convert(row, value, mpu)
    except TypeError as exc:
        reason: str | None = str(exc)
    else:
        reason = _setting_problem(row, typed)
        if reason is None:
            return typed
    shown = f"{value:g}" if is_number(value) else repr(value)
    raise SceneError(f"attribute {row.usd} is {shown}, {reason}", file=file, where=where,
                     hint=f"{row.why}; author {row.wanted()}")


def _setting_problem(row: Input, value: Any) -> str | None:
    if row.type == TOKEN:
        return None if value in row.choices else f"not one of {', '.join(row.choices)}"
    if row.type in (FLOAT, DOUBLE, INT):
        return row.range.problem(value) if math.isfinite(value) else "not finite"
    return None
