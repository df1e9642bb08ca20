"""Where each shadow map looks: light-space projections fitted to what can cast visible shadows.

Pure numpy (no GL), so the plan, the tests and the renderer agree on the same matrices.
Distant lights get an orthographic box fitted to the receivers the camera can see and the casters
between them and the light, snapped to whole texels so shadows do not shimmer; spot lights a
perspective frustum from the cone; point, rect and disk lights six cube faces slightly wider than
90 degrees so filtering never crosses a face edge.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scene import DISTANT
from ..scene.frame import LightState

CUBE_MARGIN_TEXELS = 6  # extra texels around each cube face: the widest filter that stays seamless
# +X, -X, +Y, -Y, +Z, -Z: the axis each face looks along, and its up vector (OpenGL cube convention).
CUBE_FACES = [((1, 0, 0), (0, -1, 0)), ((-1, 0, 0), (0, -1, 0)), ((0, 1, 0), (0, 0, 1)),
              ((0, -1, 0), (0, 0, -1)), ((0, 0, 1), (0, -1, 0)), ((0, 0, -1), (0, -1, 0))]


@dataclass(frozen=True)
class ShadowView:
    """One shadow-map tile's camera: world -> clip, and what the shader needs to filter it."""

    view: np.ndarray  # world -> light space (light looks down its -Z)
    projection: np.ndarray
    near: float
    far: float
    orthographic: bool
    texel_world: float  # world size of one texel: at unit distance (perspective) or absolute (ortho)
    extent: float  # ortho: width of the box (m); perspective: 2*tan(fov/2)

    @property
    def view_projection(self) -> np.ndarray:
        return self.projection @ self.view


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def world_box(bounds: tuple[np.ndarray, np.ndarray], transform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = box_corners(*bounds) @ transform[:3, :3].T + transform[:3, 3]
    return corners.min(axis=0), corners.max(axis=0)


def _look(eye: np.ndarray, forward: np.ndarray, up_hint: np.ndarray | None = None) -> np.ndarray:
    """World -> light-space matrix for a view at ``eye`` looking along ``forward``."""
    f = forward / np.linalg.norm(forward)
    up = np.array([0.0, 1.0, 0.0]) if up_hint is None else np.asarray(up_hint, dtype=np.float64)
    if abs(float(np.dot(up, f))) > 0.99:
        up = np.array([1.0, 0.0, 0.0])
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, true_up, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _ortho(l: float, r: float, b: float, t: float, n: float, f: float) -> np.ndarray:
    return np.array([[2 / (r - l), 0, 0, -(r + l) / (r - l)],
                     [0, 2 / (t - b), 0, -(t + b) / (t - b)],
                     [0, 0, -2 / (f - n), -(f + n) / (f - n)],
                     [0, 0, 0, 1]], dtype=np.float64)


def _perspective(tan_half: float, n: float, f: float) -> np.ndarray:
    c = 1.0 / tan_half
    return np.array([[c, 0, 0, 0], [0, c, 0, 0],
                     [0, 0, (f + n) / (n - f), 2 * f * n / (n - f)],
                     [0, 0, -1, 0]], dtype=np.float64)


def _near_far(eye: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]], tan_half: float) -> tuple[float, float]:
    """Depth range from a point light to everything it may shadow (far/near <= 1e5), for a frustum
    of half-width ``tan_half`` (in x and y, at unit depth).

    Depth runs along the view axis, not along the ray: a point at distance d inside the frustum
    lies at depth d / sqrt(1 + 2 tan_half^2) or more, so near is the nearest box's distance scaled
    by that (and 0.9). Near at the distance itself clipped casters seen off the axis (a cube face's
    corner sees them at depth d / sqrt(3)), and light leaked through them.
    """
    if not boxes:
        return 0.01, 1.0
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    far = float(np.linalg.norm(np.maximum(np.abs(lo - eye), np.abs(hi - eye)))) * 1.01 + 1e-6
    nearest = min(float(np.linalg.norm(np.clip(eye, b[0], b[1]) - eye)) for b in boxes)
    near = max(0.9 * nearest / math.sqrt(1.0 + 2.0 * tan_half * tan_half), far * 1e-5, 1e-6)
    return near, max(far, 2.0 * near)  # boxes within a micron of the light: still a depth range


def distant_view(light: LightState, receivers: tuple[np.ndarray, np.ndarray],
                 casters: list[tuple[np.ndarray, np.ndarray]], resolution: int) -> ShadowView:
    """Orthographic box around the visible receivers, deep enough for every caster towards the light."""
    m = light.transform
    to_light = m[:3, 2] / np.linalg.norm(m[:3, 2])
    view = _look(np.zeros(3), -to_light)
    rc = box_corners(*receivers) @ view[:3, :3].T
    x0, y0 = rc[:, 0].min(), rc[:, 1].min()
    x1, y1 = rc[:, 0].max(), rc[:, 1].max()
    z_lo, z_hi = rc[:, 2].min(), rc[:, 2].max()
    for box in casters:
        cc = box_corners(*box) @ view[:3, :3].T
        if cc[:, 0].max() >= x0 and cc[:, 0].min() <= x1 and cc[:, 1].max() >= y0 and cc[:, 1].min() <= y1:
            z_hi = max(z_hi, cc[:, 2].max())
    # Stable extent: the box's diagonal, quantised to 1/16 of its power of two, then texel-snapped.
    span = max(math.hypot(x1 - x0, y1 - y0), 1e-6)
    step = 2.0 ** math.floor(math.log2(span)) / 16.0
    extent = math.ceil(span / step) * step
    texel = extent / resolution
    cx = math.floor(((x0 + x1) / 2) / texel) * texel
    cy = math.floor(((y0 + y1) / 2) / texel) * texel
    depth = max(z_hi - z_lo, 1e-6)
    near, far = -z_hi - 0.01 * depth, -z_lo + 0.01 * depth
    proj = _ortho(cx - extent / 2, cx + extent / 2, cy - extent / 2, cy + extent / 2, near, far)
    return ShadowView(view, proj, near, far, True, texel, extent)


def box_in_frustum(box: tuple[np.ndarray, np.ndarray], view_projection: np.ndarray) -> bool:
    """False only when the box lies wholly outside one plane of the frustum (conservative)."""
    clip = np.hstack([box_corners(*box), np.ones((8, 1))]) @ view_projection.T
    w = clip[:, 3]
    return not any(np.all(clip[:, a] > w) or np.all(clip[:, a] < -w) for a in range(3))


def spot_view(light: LightState, boxes: list[tuple[np.ndarray, np.ndarray]], resolution: int) -> ShadowView:
    """Perspective frustum covering the light's cone, its depth range fitted to what lies inside."""
    m = light.transform
    eye, axis = m[:3, 3], -m[:3, 2]
    half = math.radians(min(max(light.cone_angle, 0.5), 85.0))
    tan_half = math.tan(half) * (1.0 + 2.0 * CUBE_MARGIN_TEXELS / resolution)
    view = _look(eye, axis)
    near, far = _near_far(eye, boxes, tan_half)
    inside = [b for b in boxes if box_in_frustum(b, _perspective(tan_half, near, far) @ view)]
    near, far = _near_far(eye, inside, tan_half)
    return ShadowView(view, _perspective(tan_half, near, far), near, far, False,
                      2.0 * tan_half / resolution, 2.0 * tan_half)


def cube_views(light: LightState, boxes: list[tuple[np.ndarray, np.ndarray]], resolution: int) -> list[ShadowView]:
    """Six faces around a point-like light, each widened by CUBE_MARGIN_TEXELS."""
    eye = light.transform[:3, 3]
    inner = resolution - 2 * CUBE_MARGIN_TEXELS
    tan_half = resolution / inner
    near, far = _near_far(eye, boxes, tan_half)
    proj = _perspective(tan_half, near, far)
    return [ShadowView(_look(eye, np.array(f, dtype=np.float64), np.array(u, dtype=np.float64)), proj, near, far,
                       False, 2.0 * tan_half / resolution, 2.0 * tan_half)
            for f, u in CUBE_FACES]


def uses_cube(light: LightState) -> bool:
    """Point, rect and disk lights without a cone need all directions (six faces)."""
    return light.kind != DISTANT and light.cone_angle >= 90.0
