"""The shading model's angular factors (docs/radiometry.md), shared by the point-like and the
area-light paths of the reference: the UsdLuxShapingAPI cone and focus, and the specular lobes."""
from __future__ import annotations

import math

import numpy as np

from ..scene.frame import LightState


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two (N, 3) arrays."""
    return np.einsum("ij,ij->i", a, b)


def cone_factor(light: LightState, cos_theta: np.ndarray) -> np.ndarray:
    """UsdLuxShapingAPI cone times focus at angle theta off the light's -Z axis."""
    out = np.power(np.maximum(cos_theta, 0.0), light.focus)
    angle = light.cone_angle
    if angle < 90.0:
        lo = math.cos(math.radians(angle))
        hi = math.cos(math.radians(angle * (1.0 - light.cone_softness)))
        if hi > lo:
            x = np.clip((cos_theta - lo) / (hi - lo), 0.0, 1.0)
            out = out * x * x * (3.0 - 2.0 * x)
        else:
            out = out * (cos_theta >= lo)
    return out


def specular_lobe(phong: bool, n: np.ndarray, ld: np.ndarray, view: np.ndarray, exponent: np.ndarray) -> np.ndarray:
    """The specular lobe of docs/radiometry.md for unit directions ``ld`` to the light (rows)."""
    if phong:
        lobe = dot(2.0 * dot(n, ld)[:, None] * n - ld, view)
    else:
        half = ld + view
        lobe = dot(n, half / np.maximum(np.linalg.norm(half, axis=1, keepdims=True), 1e-300))
    return np.power(np.maximum(lobe, 0.0), exponent)
