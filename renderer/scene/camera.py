"""Camera matrices shared by the rasterizer and the exact reference.

The aperture window is conformed to the image aspect with OpenUSD's default "fit" policy
(CameraUtilFit): the whole authored aperture stays visible and the other axis is widened.
"""
from __future__ import annotations

import math

import numpy as np

from .model import Evaluated


def fitted_apertures(camera: Evaluated, aspect: float) -> tuple[float, float]:
    """(horizontal, vertical) aperture after conforming to ``aspect`` = width / height."""
    h, v = float(camera.horizontal_aperture), float(camera.vertical_aperture)
    if h / v > aspect:
        return h, h / aspect
    return v * aspect, v


def vertical_fov(camera: Evaluated, aspect: float) -> float:
    """Vertical field of view in radians."""
    _, v = fitted_apertures(camera, aspect)
    return 2.0 * math.atan(v / (2.0 * float(camera.focal_length)))


def view_matrix(camera: Evaluated) -> np.ndarray:
    """World-to-camera (inverse of the camera's transform)."""
    return np.linalg.inv(np.asarray(camera.transform, dtype=np.float64))


def projection_matrix(camera: Evaluated, aspect: float) -> np.ndarray:
    """OpenGL perspective projection (camera space to clip space, NDC z in [-1, 1])."""
    f = 1.0 / math.tan(vertical_fov(camera, aspect) / 2.0)
    n, fa = float(camera.near), float(camera.far)
    return np.array([[f / aspect, 0, 0, 0],
                     [0, f, 0, 0],
                     [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)],
                     [0, 0, -1, 0]], dtype=np.float64)


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world matrix of a camera at ``eye`` looking at ``target`` (its -Z axis)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-12:
        right = np.cross((0.0, 0.0, 1.0), back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, eye
    return m
