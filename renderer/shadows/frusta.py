"""Where each shadow map looks: light-space projections fitted to what can cast visible shadows.

Pure numpy (no GL), so the plan, the tests and the renderer agree on the same matrices.
Distant lights get an orthographic box fitted to the receivers the camera can see and the casters
between them and the light, snapped to whole texels so shadows do not shimmer, or cascades: one
such box per slice of the view depth (practical split scheme), each fitted to its slice clipped to
the receivers' bounds, their count and size chosen by the plan (choose_layout); spot lights a
perspective frustum from the cone; point, rect and disk lights six cube faces slightly wider than
90 degrees so filtering never crosses a face edge.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scene import DISTANT
from ..scene.camera import _BOX_FACES, _clip_polygon
from ..scene.frame import LightState
from .settings import MAX_SOFT_TEXELS

CUBE_MARGIN_TEXELS = 6  # extra texels around each cube face: the widest filter that stays seamless
CASCADE_MARGIN_TEXELS = 4  # texels around each cascade's slice: room for the filter and the normal offset
# Each cascade's last CASCADE_BLEND of its far split's depth blends into the next cascade
# (shaders/include/shadows.glsl), so the next one is fitted from there on.
CASCADE_BLEND = 0.1
MAX_CASCADES = 4
PLAN_GROWTH = 4  # a map the plan sizes (choose_layout) is at most this many times its authored size a side
LAST_SPLIT = 1e30  # the split of the last cascade: every depth is nearer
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
    split: float = 0.0  # a cascade's far end in view depth (LAST_SPLIT for the last); 0: not a cascade
    nearest: float = 0.0  # a cascade's nearest receiver depth (where its texels are largest on screen)
    reach: float = MAX_SOFT_TEXELS  # texels a filter may read from its lookup and stay seamless (a cube face's margin)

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


def _light_view(light: LightState) -> np.ndarray:
    """World -> light space of a distant light: a rotation only, so texel snapping is world-fixed."""
    to_light = light.transform[:3, 2] / np.linalg.norm(light.transform[:3, 2])
    return _look(np.zeros(3), -to_light)


TEXEL_FLOOR = 2.0 ** -19  # the smallest texel, relative to the coordinates' magnitude (float32)


def _fit_ortho(view: np.ndarray, points: np.ndarray, casters: list[tuple[np.ndarray, np.ndarray]],
               span: float, resolution: int, margin: int = 0) -> ShadowView:
    """Orthographic box around light-space ``points`` (the receivers to cover) of width ``span``
    (quantised so it steps rarely, widened by ``margin`` texels), its centre snapped to whole texels,
    deep enough for every caster towards the light."""
    x0, y0 = points[:, 0].min(), points[:, 1].min()
    x1, y1 = points[:, 0].max(), points[:, 1].max()
    z_lo, z_hi = points[:, 2].min(), points[:, 2].max()
    for box in casters:
        cc = box_corners(*box) @ view[:3, :3].T
        if cc[:, 0].max() >= x0 and cc[:, 0].min() <= x1 and cc[:, 1].max() >= y0 and cc[:, 1].min() <= y1:
            z_hi = max(z_hi, cc[:, 2].max())
    # Stable extent: quantised to 1/16 of its power of two, then texel-snapped.
    # Floors relative to the coordinates too: the GL holds positions in float32, so a texel is at
    # least 2^-19 of them (about 16 of float32's steps), or a tile fitted to a speck by the camera
    # would be finer than the positions it compares (acne).
    scale = max(abs(x0), abs(x1), abs(y0), abs(y1), abs(z_lo), abs(z_hi), 1.0)
    span = max(span, 1e-6, scale * resolution * TEXEL_FLOOR)
    step = 2.0 ** math.floor(math.log2(span)) / 16.0
    # (a span a rounding error over a step keeps that step)
    extent = math.ceil(span / step - 1e-6) * step * resolution / (resolution - 2 * margin)
    texel = extent / resolution
    cx = math.floor(((x0 + x1) / 2) / texel) * texel
    cy = math.floor(((y0 + y1) / 2) / texel) * texel
    depth = max(z_hi - z_lo, extent)  # a flat slice gets a box as deep as wide: its depths stay apart
    near, far = -z_hi - 0.01 * depth, -z_lo + 0.01 * depth
    proj = _ortho(cx - extent / 2, cx + extent / 2, cy - extent / 2, cy + extent / 2, near, far)
    return ShadowView(view, proj, near, far, True, texel, extent)


def union_box(boxes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def _square_span(points: np.ndarray) -> float:
    """The side of the smallest light-space square around ``points`` (its x and y)."""
    return float(max(np.ptp(points[:, 0]), np.ptp(points[:, 1])))


def distant_view(light: LightState, receivers: tuple[np.ndarray, np.ndarray],
                 casters: list[tuple[np.ndarray, np.ndarray]], resolution: int) -> ShadowView:
    """Orthographic box around the visible receivers, deep enough for every caster towards the light.
    Its width is the larger side of the receivers' light-space bounds (not their diagonal: up to
    1.4x finer texels), plus a texel for the snapping; it moves only when the light turns or the
    seen receivers change, so a still light's map is reused while the camera moves."""
    view = _light_view(light)
    rc = box_corners(*receivers) @ view[:3, :3].T
    return _fit_ortho(view, rc, casters, _square_span(rc), resolution, margin=1)


@dataclass(frozen=True)
class ViewFrustum:
    """The main camera's frustum, for fitting cascades: its corners at the near and the far plane
    (each in the order (-1,-1), (1,-1), (1,1), (-1,1) of NDC), view depth as a world-space plane
    (depth = plane . (p, 1)) and the world size of one pixel per unit depth (perspective) or in all."""

    near_corners: np.ndarray
    far_corners: np.ndarray
    near: float
    far: float
    depth_plane: np.ndarray
    side_planes: np.ndarray  # (4, 4) world-space planes, >= 0 inside
    pixel_scale: float
    perspective: bool
    view_projection: np.ndarray  # world -> the camera's clip space

    def pixel(self, depth: float) -> float:
        """World size of one pixel (of the image's height) at view depth ``depth``."""
        return self.pixel_scale * depth if self.perspective else self.pixel_scale

    def slice_corners(self, d0: float, d1: float) -> np.ndarray:
        """The eight corners of the frustum between view depths d0 and d1 (near four first)."""
        def at(d: float) -> np.ndarray:
            return self.near_corners + (self.far_corners - self.near_corners) * ((d - self.near) / (self.far - self.near))
        return np.vstack([at(d0), at(d1)])

    def slice_planes(self, d0: float, d1: float) -> np.ndarray:
        """The six planes of the slice between d0 and d1, >= 0 inside."""
        near = self.depth_plane - np.array([0.0, 0.0, 0.0, d0])
        far = np.array([0.0, 0.0, 0.0, d1]) - self.depth_plane
        return np.vstack([self.side_planes, near, far])


def camera_frustum(view: np.ndarray, projection: np.ndarray, height: int) -> ViewFrustum:
    """The camera's ViewFrustum from its world -> view and view -> clip matrices."""
    inv = np.linalg.inv(projection @ view)
    ndc = [(-1, -1), (1, -1), (1, 1), (-1, 1)]

    def corners(z: float) -> np.ndarray:
        c = np.array([inv @ np.array([x, y, z, 1.0]) for x, y in ndc])
        return c[:, :3] / c[:, 3:]

    near_c, far_c = corners(-1.0), corners(1.0)
    plane = -view[2]
    near, far = float(plane[:3] @ near_c[0] + plane[3]), float(plane[:3] @ far_c[0] + plane[3])
    m = projection @ view
    sides = np.array([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1]])
    perspective = abs(projection[3, 2]) > 0.5
    scale = 2.0 / (projection[1, 1] * height)
    return ViewFrustum(near_c, far_c, near, far, plane, sides, scale, perspective, m)


def _slice_faces(corners: np.ndarray) -> list[list[np.ndarray]]:
    quads = ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))
    return [[corners[i] for i in q] for q in quads]


def _box_planes(lo: np.ndarray, hi: np.ndarray, slack: float) -> np.ndarray:
    eye = np.eye(3)
    return np.array([[*eye[a], -(lo[a] - slack)] for a in range(3)] + [[*-eye[a], hi[a] + slack] for a in range(3)])


def clip_slice(frustum: ViewFrustum, d0: float, d1: float, box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Vertices of the view slice [d0, d1] intersected with the box (an (n, 3) array, empty when
    they do not meet): the faces of each clipped by the planes of the other."""
    lo, hi = box
    corners = box_corners(lo, hi)
    planes = frustum.slice_planes(d0, d1)
    sides = corners @ planes[:, :3].T + planes[:, 3]  # (corner, plane), >= 0 inside
    if np.any(np.all(sides < 0.0, axis=0)):
        return np.zeros((0, 3))  # wholly outside one plane
    if np.all(sides >= 0.0):
        return corners  # wholly inside
    slack = 1e-6 * max(float(np.max(np.abs(np.concatenate([lo, hi])))), 1.0)  # a flat box still has an inside
    faces = [([corners[i] for i in f], planes) for f in _BOX_FACES]
    faces += [(f, _box_planes(lo, hi, slack)) for f in _slice_faces(frustum.slice_corners(d0, d1))]
    points: list[np.ndarray] = []
    for polygon, planes in faces:
        for plane in planes:
            polygon = _clip_polygon(polygon, plane)
            if not polygon:
                break
        points += polygon
    return np.array(points).reshape(-1, 3)


def clip_slice_boxes(frustum: ViewFrustum, d0: float, d1: float,
                     boxes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Vertices of the view slice [d0, d1] intersected with each box (one (n, 3) array)."""
    return np.vstack([clip_slice(frustum, d0, d1, box) for box in boxes] + [np.zeros((0, 3))])


def cascade_splits(near: float, far: float, count: int, split_lambda: float) -> list[float]:
    """The practical split scheme: view depths d_0 = near .. d_count = far, each a blend (weight
    ``split_lambda``) of the logarithmic split near (far/near)^(i/count) and the uniform one."""
    return [split_lambda * near * (far / near) ** (i / count) + (1.0 - split_lambda) * (near + (far - near) * i / count)
            for i in range(count + 1)]


def cascade_views(light: LightState, frustum: ViewFrustum, receivers: list[tuple[np.ndarray, np.ndarray]],
                  casters: list[tuple[np.ndarray, np.ndarray]], resolution: int, count: int,
                  split_lambda: float) -> list[ShadowView]:
    """``count`` orthographic tiles along the view depth, each fitted to its slice of the view
    clipped to the receivers' boxes (from the previous split's blend band on), texel-snapped. The
    splits span the depths where the camera sees a receiver; one tile (``count`` 1) is the map
    fitted to all of what the camera sees, no cascade (split 0).

    A slice's width is the light-space diameter of the unclipped slice at most (which moving or
    turning the camera does not change) and the larger side of the clipped part's light-space
    bounds where that is smaller; quantised, so it steps rarely: between steps texel snapping
    keeps every texel where it was.
    """
    view = _light_view(light)
    whole = clip_slice_boxes(frustum, frustum.near, frustum.far, receivers)
    if len(whole) == 0:  # the camera sees no receiver: cascades over its whole range, over the receivers
        near, far = frustum.near, frustum.far
    else:
        depths = whole @ frustum.depth_plane[:3] + frustum.depth_plane[3]
        near, far = max(float(depths.min()), frustum.near), min(float(depths.max()), frustum.far)
        far = max(far, near * 1.0001)
    splits = cascade_splits(near, far, count, split_lambda)
    out = []
    for c in range(count):
        d0 = splits[c] * (1.0 - CASCADE_BLEND) if c else splits[0]
        d1 = splits[c + 1]
        points = clip_slice_boxes(frustum, d0, d1, receivers)
        if len(points) == 0:  # nothing seen in this slice: a texel's worth of its middle
            points = frustum.slice_corners(d0, d1).mean(axis=0, keepdims=True)
        nearest = float(np.min(points @ frustum.depth_plane[:3] + frustum.depth_plane[3]))
        lp = points @ view[:3, :3].T
        slice_lp = frustum.slice_corners(d0, d1) @ view[:3, :3].T
        span = min(_square_span(lp),
                   float(np.max(np.linalg.norm(slice_lp[:, None, :2] - slice_lp[None, :, :2], axis=-1))))
        fitted = _fit_ortho(view, lp, casters, span, resolution, CASCADE_MARGIN_TEXELS)
        split = d1 if c < count - 1 else (LAST_SPLIT if count > 1 else 0.0)
        out.append(ShadowView(fitted.view, fitted.projection, fitted.near, fitted.far, True, fitted.texel_world,
                              fitted.extent, split, max(nearest, frustum.near)))
    return out


def texels_per_pixel(views: list[ShadowView], frustum: ViewFrustum) -> float:
    """The largest ratio of a tile's texel to a pixel where its nearest receiver is seen: above 1
    the shadow map, not the image, resolves the shadow's edges."""
    return max(v.texel_world / frustum.pixel(max(v.nearest, frustum.near)) for v in views)


@dataclass(frozen=True)
class CascadeFit:
    """What a distant light's tiles are fitted to on one frame: the light, the camera's frustum,
    the receivers it sees and the casters."""

    light: LightState
    frustum: ViewFrustum
    receivers: list[tuple[np.ndarray, np.ndarray]]
    casters: list[tuple[np.ndarray, np.ndarray]]


def choose_layout(fits: list[CascadeFit], resolution: int, split_lambda: float,
                  max_resolution: int) -> tuple[int, int]:
    """(cascades, tile size) of a distant light whose count the plan chooses: the fewest cascades
    (1 to MAX_CASCADES), then the smallest size (``resolution``, grown in steps of sqrt(2), whole
    multiples of 16, up to PLAN_GROWTH times it and ``max_resolution``), whose texels are no larger than a pixel where the camera sees them on
    every frame of ``fits``. One larger map comes before two cascades: it costs its depth pass,
    where a cascade costs every pixel of the main pass a selection and, across its blend band, a
    second filtered lookup. Where no layout is that fine, the one whose worst texel is smallest
    (the fewest texels among equals); the shadow budget may then halve it."""
    steps = range(2 * int(math.log2(PLAN_GROWTH)) + 1)  # sqrt(2) apart: half the texels of the next power of two
    sizes = [resolution] + [16 * round(resolution * 2 ** (k / 2) / 16) for k in steps[1:]]
    sizes = [size for size in sizes if size <= max(max_resolution, resolution)]
    best: tuple[tuple[float, int], int, int] | None = None
    for count in range(1, MAX_CASCADES + 1):
        for size in sizes:
            worst = max(texels_per_pixel(cascade_views(f.light, f.frustum, f.receivers, f.casters, size, count,
                                                       split_lambda), f.frustum) for f in fits)
            if worst <= 1.0:
                return count, size
            key = (round(worst, 3), count * size * size)
            if best is None or key < best[0]:
                best = (key, count, size)
    assert best is not None
    return best[1], best[2]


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


def cube_margin(resolution: int, light: LightState, boxes: list[tuple[np.ndarray, np.ndarray]],
                soft: bool) -> int:
    """Texels beyond each cube face's edge: CUBE_MARGIN_TEXELS, or for PCSS (``soft``) room for the
    widest disk this light can draw and a bilinear tap, at most MAX_SOFT_TEXELS + 1 and an eighth
    of the tile. A PCSS disk that reached past the margin read the face's clamped edge there: a
    seam across the wide penumbrae of area lights. But a margin is texels the face loses, so it is
    no wider than the light needs: both of pcss.glsl's radii are under L / (near x texel) texels
    for a light of size L (the blocker lies past the near plane), and a 1 cm lamp needs a few
    where 64 coarsened its faces by 13 % and lit the inside corners of a closed box."""
    if not soft:
        return CUBE_MARGIN_TEXELS
    widest = min(MAX_SOFT_TEXELS + 1, resolution // 8)
    # The least near plane any margin up to `widest` gives (the widest frustum), and the least texel.
    near, _ = _near_far(light.transform[:3, 3], boxes, resolution / (resolution - 2 * widest))
    reach = light.emission.shadow_radius / (near * 2.0 / resolution)
    return int(min(widest, max(CUBE_MARGIN_TEXELS, math.ceil(reach) + 1)))


def cube_views(light: LightState, boxes: list[tuple[np.ndarray, np.ndarray]], resolution: int,
               margin: int = CUBE_MARGIN_TEXELS) -> list[ShadowView]:
    """Six faces around a point-like light, each widened by ``margin`` texels (``cube_margin``),
    each with the near plane of what lies in it (``_face_near``)."""
    eye = light.transform[:3, 3]
    inner = resolution - 2 * margin
    tan_half = resolution / inner
    near, far = _near_far(eye, boxes, tan_half)
    views = []
    for f, u in CUBE_FACES:
        view = _look(eye, np.array(f, dtype=np.float64), np.array(u, dtype=np.float64))
        face_near = _face_near(view, boxes, tan_half, near, far)
        views.append(ShadowView(view, _perspective(tan_half, face_near, far), face_near, far, False,
                                2.0 * tan_half / resolution, 2.0 * tan_half, reach=float(margin - 1)))
    return views


def _face_near(view: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]], tan_half: float,
               near: float, far: float) -> float:
    """A cube face's near plane: 0.9 of the least depth of a box corner in it, or ``near`` (the
    light's, from the nearest box in any direction) where that is nearer. Depth is linear, so a
    box's least corner depth bounds the depth of its part in the face. The casters' slope offset
    is clamped in window depth, which is its SLOPE_CLAMP_TEXELS texels at the near plane and z /
    near times that at depth z: a face whose near plane was the light's, far nearer than what it
    sees, pushed steep walls far behind the floor beside them and lit their inside corners."""
    projection = _perspective(tan_half, near, far) @ view
    depths = [float(-(np.hstack([box_corners(*b), np.ones((8, 1))]) @ view.T)[:, 2].max())
              for b in boxes if box_in_frustum(b, projection)]  # light space looks down -Z
    return max(near, 0.9 * min(depths)) if depths else near


def uses_cube(light: LightState) -> bool:
    """Point, rect and disk lights without a cone need all directions (six faces)."""
    return light.kind != DISTANT and light.cone_angle >= 90.0
