"""UsdLux radiometry, exactly as docs/radiometry.md states it.

Turns a light's authored inputs (evaluated at one time) into what the shaders need: the radiant
intensity J of point-like lights (W/sr-like units: E = J cos(theta) / d^2), the irradiance E of
distant lights at normal incidence, and the radiance of a constant dome.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .model import CYLINDER, DISK, DISTANT, DOME, RECT, SPHERE

# Linear Rec.709/sRGB from CIE XYZ.
_XYZ_TO_RGB = np.array([[3.2404542, -1.5371385, -0.4985314],
                        [-0.9692660, 1.8760108, 0.0415560],
                        [0.0556434, -0.2040259, 1.0572252]])
_REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def _lobe(lam: np.ndarray, mu: float, s1: float, s2: float) -> np.ndarray:
    s = np.where(lam < mu, s1, s2)
    return np.exp(-0.5 * ((lam - mu) / s) ** 2)


def _blackbody_rgb(kelvin: float) -> np.ndarray:
    """Linear Rec.709 colour of a Planck radiator, CIE 1931 observer (Wyman-Sloan-Shirley fit)."""
    lam = np.arange(360.0, 831.0, 1.0)
    x = 1.056 * _lobe(lam, 599.8, 37.9, 31.0) + 0.362 * _lobe(lam, 442.0, 16.0, 26.7) \
        - 0.065 * _lobe(lam, 501.1, 20.4, 26.2)
    y = 0.821 * _lobe(lam, 568.8, 46.9, 40.5) + 0.286 * _lobe(lam, 530.9, 16.3, 31.1)
    z = 1.217 * _lobe(lam, 437.0, 11.8, 36.0) + 0.681 * _lobe(lam, 459.0, 26.0, 13.8)
    metres = lam * 1e-9
    planck = 1.0 / (metres ** 5 * (np.exp(1.4387769e-2 / (metres * kelvin)) - 1.0))
    xyz = np.array([np.sum(planck * x), np.sum(planck * y), np.sum(planck * z)])
    return _XYZ_TO_RGB @ xyz


@lru_cache(maxsize=4096)
def color_temperature_rgb(kelvin: float) -> tuple[float, float, float]:
    """Colour-temperature tint, normalised so 6500 K is (1, 1, 1) and the luminance is 1."""
    kelvin = float(min(max(kelvin, 1000.0), 40000.0))
    rgb = np.maximum(_blackbody_rgb(kelvin) / _blackbody_rgb(6500.0), 0.0)
    return tuple(float(c) for c in rgb / float(_REC709_LUMA @ rgb))


@dataclass(frozen=True)
class LightInputs:
    """A light's authored inputs at one time (overrides applied) that its emission follows from;
    renderer/scene/frame.py builds it while evaluating the light, which then carries the result."""

    kind: str
    transform: np.ndarray
    intensity: float
    exposure: float
    color: np.ndarray
    enable_color_temperature: bool
    color_temperature: float
    normalize: bool
    radius: float
    width: float
    height: float
    angle: float
    treat_as_point: bool
    length: float = 1.0
    treat_as_line: bool = False


def emitted_radiance(light: LightInputs) -> np.ndarray:
    """L = intensity * 2^exposure * color (* colour temperature), before ``normalize``; inf (never an
    OverflowError or a numpy warning) where that leaves float64: renderer/scene/checks.py refuses it."""
    with np.errstate(over="ignore", invalid="ignore"):
        rgb = float(light.intensity) * np.exp2(float(light.exposure)) * np.asarray(light.color, dtype=np.float64)
        if light.enable_color_temperature:
            rgb = rgb * np.asarray(color_temperature_rgb(float(light.color_temperature)))
    return rgb


def axis_scales(transform: np.ndarray) -> np.ndarray:
    """World-space lengths of the light's local X, Y, Z axes."""
    return np.linalg.norm(np.asarray(transform)[:3, :3], axis=0)


def surface_area(light: LightInputs) -> float:
    """World-space emitting area (m^2) that ``normalize`` divides by."""
    sx, sy, sz = axis_scales(light.transform)
    if light.kind == SPHERE:
        r = float(light.radius) * (sx + sy + sz) / 3.0
        return 4.0 * math.pi * r * r
    if light.kind == DISK:
        return math.pi * float(light.radius) ** 2 * sx * sy
    if light.kind == RECT:
        return float(light.width) * float(light.height) * sx * sy
    if light.kind == CYLINDER:  # the side only: UsdLux's cylinder does not emit from its caps
        return 2.0 * math.pi * cylinder_radius(light) * float(light.length) * sx
    raise ValueError(f"{light.kind} lights have no surface area")


def cylinder_radius(light: LightInputs) -> float:
    """A CylinderLight's world radius: its axis is the local X, so Y and Z scale the radius."""
    _, sy, sz = axis_scales(light.transform)
    return float(light.radius) * (sy + sz) / 2.0


def shaded_as_area(kind: str, treat_as_point: bool) -> bool:
    """Whether the shaders integrate the light over its surface (docs/radiometry.md, "Area
    lights"): rect, disk, cylinder, and a sphere unless ``treatAsPoint``."""
    return kind in (RECT, DISK, CYLINDER) or (kind == SPHERE and not treat_as_point)


@dataclass(frozen=True)
class Emission:
    """What one light delivers, in the form the shading model uses.

    ``rgb`` is J (radiant intensity along the light's axis, for sphere/rect/disk lights), E
    (irradiance at normal incidence, for distant lights) or L (radiance, for domes).
    """

    rgb: np.ndarray
    shadow_radius: float  # size of the emitter for soft shadows (m, or radians for distant)
    # Area emitters: the area J refers to (J = L * projected_area: pi r^2 for a sphere, the area
    # for rect and disk, 2 r length for a cylinder seen side-on), so L = J / projected_area; 0 otherwise.
    projected_area: float = 0.0


def emission(light: LightInputs) -> Emission:
    with np.errstate(over="ignore", invalid="ignore"):
        return _emission(light)


def _emission(light: LightInputs) -> Emission:
    L = emitted_radiance(light)
    kind = light.kind
    if kind == DOME:
        return Emission(L, 0.0)
    if kind == DISTANT:
        half = math.radians(max(float(light.angle), 0.0)) / 2.0
        solid = math.pi * math.sin(min(half, math.pi / 2)) ** 2
        if light.normalize or solid == 0.0:
            return Emission(L, half)
        return Emission(L * solid, half)
    area = surface_area(light)
    if kind == SPHERE:
        r = math.sqrt(area / (4.0 * math.pi))
        J = L / 4.0 if light.normalize else L * math.pi * r * r
        return Emission(J, 0.0 if light.treat_as_point else r, math.pi * r * r)
    if kind in (RECT, DISK):
        # One-sided cosine emitter: seen from afar J(theta) = L * A * cos(theta), total power pi*L*A.
        J = L if light.normalize else L * area
        return Emission(J, math.sqrt(area / math.pi), area)
    if kind == CYLINDER:
        # Seen side-on from afar the side is a 2 r x length rectangle of radiance L: J = L * 2 r length.
        side = 2.0 * cylinder_radius(light) * float(light.length) * axis_scales(light.transform)[0]
        J = L * side / area if light.normalize else L * side
        return Emission(J, 0.0 if light.treat_as_line else math.sqrt(side / math.pi), side)
    raise ValueError(f"unknown light kind {kind!r}")
