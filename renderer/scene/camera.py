"""Camera matrices shared by the rasterizer and the exact reference, and the framing camera of a
stage without one.

The aperture window is conformed to the image aspect with OpenUSD's default "fit" policy
(CameraUtilFit): the whole authored aperture stays visible and the other axis is widened. The
aperture offsets shift the window (GfCamera's frustum window). An orthographic camera's aperture
is in tenths of a metre (GfCamera's tenths of a scene unit, converted by the loader); its depth is
linear, as the distant lights' shadow maps are.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import SceneError
from .frame import CameraState
from .model import Camera, Scene
from .track import Track

PERSPECTIVE, ORTHOGRAPHIC = "perspective", "orthographic"
APERTURE_UNIT = 0.1  # GfCamera: an orthographic aperture of 10 is one unit (here a metre) wide


def camera_problem(camera: CameraState) -> str | None:
    """Why no image can be made through this camera state, or None: the matrices below divide by
    the focal length, the apertures and far - near, and invert the transform."""
    for name in ("focal_length", "horizontal_aperture", "vertical_aperture"):
        value = float(getattr(camera, name))
        if not (math.isfinite(value) and value > 0.0):
            return f"{name.replace('_', ' ')} is {value:g}, not above 0"
    near, far = float(camera.near), float(camera.far)
    if not (math.isfinite(near) and math.isfinite(far) and 0.0 < near < far):
        return f"clipping range is ({near:g}, {far:g}), not 0 < near < far"
    m = np.asarray(camera.transform, dtype=np.float64)
    if not np.all(np.isfinite(m)):
        return "transform holds NaN or inf"
    scale = float(np.max(np.abs(m[:3, :3])))
    if scale == 0.0 or abs(float(np.linalg.det(m[:3, :3]))) <= 1e-12 * scale ** 3:
        return "transform is singular (scaled to 0 on an axis): it has no view direction"
    return None


def _require(camera: CameraState) -> None:
    problem = camera_problem(camera)
    if problem is not None:
        raise SceneError(f"camera {problem}", where=camera.path or None,
                         hint="author a positive focal length and apertures, 0 < near < far, an invertible transform")


def fitted_apertures(camera: CameraState, aspect: float) -> tuple[float, float]:
    """(horizontal, vertical) aperture after conforming to ``aspect`` = width / height."""
    _require(camera)
    h, v = float(camera.horizontal_aperture), float(camera.vertical_aperture)
    if h / v > aspect:
        return h, h / aspect
    return v * aspect, v


def vertical_fov(camera: CameraState, aspect: float) -> float:
    """Vertical field of view in radians."""
    _, v = fitted_apertures(camera, aspect)
    return 2.0 * math.atan(v / (2.0 * float(camera.focal_length)))


def view_matrix(camera: CameraState) -> np.ndarray:
    """World-to-camera (inverse of the camera's transform)."""
    _require(camera)
    return np.linalg.inv(np.asarray(camera.transform, dtype=np.float64))


def projection_matrix(camera: CameraState, aspect: float, near: float | None = None,
                      far: float | None = None) -> np.ndarray:
    """OpenGL projection, perspective or orthographic (camera space to clip space, NDC z in
    [-1, 1]), its window shifted by the aperture offsets; ``near`` and ``far`` replace the
    camera's clipping range (see ``fitted_clipping_range``)."""
    h, v = fitted_apertures(camera, aspect)
    # the window's centre in NDC: an offset of half the aperture moves it by one half-image
    cx, cy = 2.0 * float(camera.horizontal_aperture_offset) / h, 2.0 * float(camera.vertical_aperture_offset) / v
    n = float(camera.near) if near is None else near
    fa = float(camera.far) if far is None else far
    if not 0.0 < n < fa:
        raise SceneError(f"clipping range ({n:g}, {fa:g}) is not 0 < near < far", where=camera.path,
                         hint="author a positive near distance below the far one")
    if camera.projection == ORTHOGRAPHIC:
        sx, sy = 2.0 / (h * APERTURE_UNIT), 2.0 / (v * APERTURE_UNIT)
        return np.array([[sx, 0, 0, -cx],
                         [0, sy, 0, -cy],
                         [0, 0, -2.0 / (fa - n), (fa + n) / (n - fa)],
                         [0, 0, 0, 1]], dtype=np.float64)
    focal = float(camera.focal_length)
    return np.array([[2.0 * focal / h, 0, cx, 0],
                     [0, 2.0 * focal / v, cy, 0],
                     [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)],
                     [0, 0, -1, 0]], dtype=np.float64)


def framing_camera(scene: Scene, frames: np.ndarray, fov_degrees: float = 40.0) -> Camera:
    """A camera that sees every instance of ``scene`` on every frame of ``frames``: for a stage
    without a camera. It looks down and along -Z at the centre of the bounds over the range,
    from where the bounding sphere fills the vertical field of view."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    frames = frames if len(frames) else np.array([scene.start])  # an empty range still gets a camera
    for inst in scene.instances:
        mlo, mhi = scene.meshes[inst.mesh].bounds
        corners = np.array([[x, y, z] for x in (mlo[0], mhi[0]) for y in (mlo[1], mhi[1]) for z in (mlo[2], mhi[2])])
        for t in (frames if inst.transform.is_animated else frames[:1]):
            m = np.asarray(inst.transform.at(float(t)))
            world = corners @ m[:3, :3].T + m[:3, 3]
            lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    fov = math.radians(fov_degrees)
    dist = radius / math.sin(fov / 2)
    eye = centre + dist * np.array([0.0, 0.5, 1.0]) / math.sqrt(1.25)
    vertical = 2 * 50.0 * math.tan(fov / 2)
    return Camera(path="/__luces_framing_camera", transform=Track.constant(look_at(eye, centre)),
                  focal_length=Track.constant(50.0), vertical_aperture=Track.constant(vertical),
                  horizontal_aperture=Track.constant(vertical * 16 / 9), near=dist * 1e-3, far=dist * 4,
                  framing=True)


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


# The six faces of a box whose corners are numbered 4x + 2y + z (as shadows.frusta.box_corners
# orders them), each as a cycle of corners.
_BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
_CLIP_MARGIN = 0.01  # the fitted range is widened by 1 %: vertices are transformed in float32


def _clip_polygon(polygon: list[np.ndarray], plane: np.ndarray) -> list[np.ndarray]:
    """Sutherland-Hodgman: the part of a convex polygon where plane . (p, 1) >= 0."""
    out = []
    for a, b in zip(polygon, polygon[1:] + polygon[:1]):
        da, db = float(plane[:3] @ a + plane[3]), float(plane[:3] @ b + plane[3])
        if da >= 0.0:
            out.append(a)
        if (da >= 0.0) != (db >= 0.0):
            out.append(a + (b - a) * (da / (da - db)))
    return out


def _visible_depths(side_planes: list[np.ndarray], corners: np.ndarray, eye_inside: bool) -> list[float]:
    """View depths at the vertices of (box with view-space ``corners``) within the side planes:
    the extremes of depth over that convex piece lie among them."""
    depths = [0.0] if eye_inside else []
    for face in _BOX_FACES:
        polygon = [corners[i] for i in face]
        for plane in side_planes:
            polygon = _clip_polygon(polygon, plane)
            if not polygon:
                break
        depths += [-float(v[2]) for v in polygon]
    return depths


def fitted_clipping_range(camera: CameraState, aspect: float,
                          boxes: list[tuple[tuple[np.ndarray, np.ndarray], np.ndarray]]) -> tuple[float, float]:
    """The camera's clipping range narrowed to the depths where the boxes (object bounds and their
    object-to-camera matrices) can be seen, so that a tiny authored near plane does not spend the
    depth buffer's precision on empty space: nothing is clipped that the camera's range keeps."""
    near, far = float(camera.near), float(camera.far)
    p = projection_matrix(camera, aspect)
    side_planes = np.array([p[3] + p[0], p[3] - p[0], p[3] + p[1], p[3] - p[1]])
    depths: list[float] = []
    for (lo, hi), to_camera in boxes:
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        view = corners @ to_camera[:3, :3].T + to_camera[:3, 3]
        sides = view @ side_planes[:, :3].T + side_planes[:, 3]  # (corner, plane): >= 0 inside
        if np.any(np.all(sides < 0.0, axis=0)):
            continue  # wholly outside one side plane (a box around the camera never is)
        if np.all(sides >= 0.0):
            depths += [float(-view[:, 2].min()), float(-view[:, 2].max())]  # wholly inside: its corners
            continue
        eye = np.linalg.solve(to_camera[:3, :3], -to_camera[:3, 3])  # the camera in object space
        inside = bool(np.all(eye >= lo) and np.all(eye <= hi))
        depths += _visible_depths(list(side_planes), view, inside)
    if not depths:
        return near, far
    fitted_near = max(near, min(depths) * (1.0 - _CLIP_MARGIN))
    fitted_far = min(far, max(depths) * (1.0 + _CLIP_MARGIN))
    return (fitted_near, fitted_far) if fitted_far > fitted_near else (near, far)
