"""Area lights in the reference: each pixel integrates the emitter by stratified sampling of its
surface, with a shadow ray per sample, so area-light tests and ``luces quality`` have ground truth.

Rect, disk and cylinder lights are sampled uniformly over their area (jittered strata of the
rect's (u, v), the disk's (r^2, phi), the cylinder side's (x, phi)); a sphere by uniform
directions in the cone it subtends (its visible cap, sampled in solid angle). A light that looks
large gets 32 x 32 strata per pixel, and then the estimate of an unshadowed pixel is within 0.1% of
the closed forms (the tests check it against Lambert's polygon formula and the sphere's form
factor); one that looks small from every shaded point gets fewer (``strata_side``), as its
integrand varies less over it. The emitted
radiance is the light's L (renderer/scene/radiometry.py: J over the projected area J refers to),
times the ShapingAPI cone and focus of the direction from the light's centre to the shaded point
(as the renderer: a spot's cone edge stays where its axis and angle put it, whatever its size).
"""
from __future__ import annotations

import math

import numpy as np

from ..scene.frame import LightState
from ..scene.model import DISK, RECT, SPHERE
from ..scene.radiometry import axis_scales
from .lobes import cone_factor, specular_lobe
from .raycast import Hits, RayScene

AREA_SAMPLES = 1024  # strata per pixel (32 x 32) at most
_MIN_SIDE = 8  # strata per side at least (64 a pixel)
_SIDE_PER_RADIAN = 100.0  # strata per side per radian of the light's angular radius
_RAYS_PER_CHUNK = 1 << 20
_SEED = 20240618  # fixed: the reference is reproducible


def _strata(count: int, samples: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(count, samples) jittered stratified (u, v) in [0, 1)^2: one sample per cell of a square grid."""
    side = max(int(round(math.sqrt(samples))), 1)
    i, j = np.divmod(np.arange(side * side), side)
    u = (i[None, :] + rng.random((count, side * side))) / side
    v = (j[None, :] + rng.random((count, side * side))) / side
    return u, v


def _extent(light: LightState) -> float:
    """The radius of a sphere about the light's centre that holds the whole emitter (m)."""
    scale = float(np.max(axis_scales(light.transform)))
    if light.kind == RECT:
        return 0.5 * math.hypot(light.width, light.height) * scale
    if light.kind == DISK or light.kind == SPHERE:
        return light.radius * scale
    return math.hypot(0.5 * light.length, light.radius) * scale  # cylinder


def strata_side(light: LightState, points: np.ndarray, samples: int = AREA_SAMPLES) -> int:
    """Strata per side for ``light`` at ``points``: ceil(100 alpha) within 8 .. sqrt(samples), alpha the
    light's angular radius from the nearest point. Jittered strata of an integrand that varies by
    about alpha over the light leave an error of about alpha / strata: 0.1% or less either way."""
    most = max(int(round(math.sqrt(samples))), 1)
    if len(points) == 0:
        return most
    extent = _extent(light)
    nearest = float(np.min(np.linalg.norm(points - _frame(light)[0], axis=1)))
    alpha = math.asin(min(extent / nearest, 1.0)) if nearest > 0.0 else math.pi / 2
    return int(min(max(math.ceil(_SIDE_PER_RADIAN * alpha), _MIN_SIDE), most))


def _frame(light: LightState) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centre, and the light's local X, Y, Z axes in world space (with their scale)."""
    m = np.asarray(light.transform, dtype=np.float64)
    return m[:3, 3], m[:3, 0], m[:3, 1], m[:3, 2]


def _surface_samples(light: LightState, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Points (C, S, 3) on a rect, disk or cylinder light, their unit emitting normals and the area."""
    c, x, y, z = _frame(light)
    if light.kind == RECT:
        points = c + ((u - 0.5) * light.width)[..., None] * x + ((v - 0.5) * light.height)[..., None] * y
        area = light.width * light.height * float(np.linalg.norm(np.cross(x, y)))
        normal = np.broadcast_to(-z / np.linalg.norm(z), points.shape)
    elif light.kind == DISK:
        r, phi = light.radius * np.sqrt(u), 2.0 * math.pi * v
        points = c + (r * np.cos(phi))[..., None] * x + (r * np.sin(phi))[..., None] * y
        area = math.pi * light.radius ** 2 * float(np.linalg.norm(np.cross(x, y)))
        normal = np.broadcast_to(-z / np.linalg.norm(z), points.shape)
    else:  # cylinder: the side along local X; the caps do not emit
        scale = axis_scales(light.transform)
        radius = light.radius * (scale[1] + scale[2]) / 2.0
        ey, ez = y / np.linalg.norm(y), z / np.linalg.norm(z)
        phi = 2.0 * math.pi * v
        normal = np.cos(phi)[..., None] * ey + np.sin(phi)[..., None] * ez
        points = c + ((u - 0.5) * light.length)[..., None] * x + radius * normal
        area = 2.0 * math.pi * radius * light.length * scale[0]
    return points, normal, area


def _sphere_samples(light: LightState, p: np.ndarray, u: np.ndarray, v: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Directions (C, S, 3) uniform in the cone the sphere subtends at each point, the distance to its
    surface along them, the weight per sample (solid angle / S) and which points lie inside it."""
    c, *_ = _frame(light)
    radius = light.radius * float(np.mean(axis_scales(light.transform)))
    to = c - p
    d = np.linalg.norm(to, axis=1)
    inside = d <= radius
    w = to / np.where(d > 0.0, d, 1.0)[:, None]
    cos_max = np.sqrt(np.maximum(1.0 - (radius / np.where(inside, radius * 2.0, d)) ** 2, 0.0))
    helper = np.where(np.abs(w[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t1 = np.cross(helper, w)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(w, t1)
    cos = 1.0 - u * (1.0 - cos_max[:, None])
    sin = np.sqrt(np.maximum(1.0 - cos * cos, 0.0))
    phi = 2.0 * math.pi * v
    dirs = (cos[..., None] * w[:, None] + (sin * np.cos(phi))[..., None] * t1[:, None]
            + (sin * np.sin(phi))[..., None] * t2[:, None])
    b = cos * d[:, None]  # nearest root of |p + t w - c| = radius
    dist = b - np.sqrt(np.maximum(b * b - (d * d - radius * radius)[:, None], 0.0))
    weight = 2.0 * math.pi * (1.0 - cos_max) / u.shape[1]
    return dirs, dist, np.broadcast_to(weight[:, None], u.shape), inside


def _tinted(total: np.ndarray, lit: np.ndarray, shadow_color: np.ndarray) -> np.ndarray:
    """(N, 3): the lit part, plus the shadowed part times ShadowAPI's shadow colour (sums (N,) or
    (N, 3) per channel)."""
    if total.ndim == 1:
        total, lit = total[:, None], lit[:, None]
    return lit + (total - lit) * shadow_color


def _sums(w: np.ndarray, f: np.ndarray, tint: np.ndarray | None) -> np.ndarray:
    """Sum over samples of w * f, per channel where a texture tints each sample ((C, S, 3))."""
    return np.sum(w * f, axis=1) if tint is None else np.einsum("cs,csk->ck", w * f, tint)


def area_light(rays: RayScene, light: LightState, hits: Hits, n: np.ndarray, view: np.ndarray, k_d: np.ndarray,
               k_s: np.ndarray, exponent: np.ndarray, phong: bool, samples: int = AREA_SAMPLES
               ) -> tuple[np.ndarray, np.ndarray]:
    """Light ``light``'s reflected radiance (N, 3) at the hits (shading normals ``n``, unit ``view``),
    and its visibility (N,): the lit fraction of its diffuse irradiance, NaN where none arrives."""
    radiance = np.asarray(light.emission.rgb, dtype=np.float64) / light.emission.projected_area
    z = _frame(light)[3]
    axis = -z / np.linalg.norm(z)  # the light's -Z: cone and focus
    shadow = light.shadow
    occluders = rays.linked(shadow.shadow_link) if shadow is not None and shadow.enabled else None
    shadow_color = np.asarray(shadow.color if shadow is not None else (0.0, 0.0, 0.0), dtype=np.float64)
    rng = np.random.default_rng(_SEED)
    count = len(hits.position)
    out = np.zeros((count, 3))
    diffuse = np.zeros(count)
    diffuse_lit = np.zeros(count)
    side = strata_side(light, hits.position, samples) ** 2
    step = max(1, _RAYS_PER_CHUNK // side)
    for lo in range(0, count, step):
        p, nn, vv = hits.position[lo:lo + step], n[lo:lo + step], view[lo:lo + step]
        u, v = _strata(len(p), side, rng)
        if light.kind == SPHERE:
            dirs, dist, weight, inside = _sphere_samples(light, p, u, v)
        else:
            points, normals, area = _surface_samples(light, u, v)
            to = points - p[:, None]
            dist = np.linalg.norm(to, axis=2)
            dirs = to / np.maximum(dist, 1e-300)[..., None]
            # one-sided: a rect or disk emits along its -Z only, a cylinder's side outwards only
            cos_e = np.maximum(-np.einsum("csk,csk->cs", dirs, normals), 0.0)
            weight = area / side * cos_e / np.maximum(dist * dist, 1e-300)
            inside = np.zeros(len(p), dtype=bool)
        from_centre = p - _frame(light)[0]
        cos_axis = from_centre @ axis / np.maximum(np.linalg.norm(from_centre, axis=1), 1e-300)
        weight = weight * cone_factor(light, cos_axis)[:, None]
        cos_n = np.einsum("csk,ck->cs", dirs, nn)
        live = (cos_n > 0.0) & (weight > 0.0)
        visible = np.ones(live.shape)
        if occluders is not None:
            ci, si = np.nonzero(live)
            reach = np.minimum(dist[ci, si], shadow.distance) if shadow.distance > 0.0 else dist[ci, si]
            blocked = occluders.occluded(p[ci], dirs[ci, si], reach, hits.geometric_normal[lo:lo + step][ci],
                                         hits.scale[lo:lo + step][ci])
            visible[ci, si] = np.where(blocked, 0.0, 1.0)
        w = np.where(live, weight, 0.0)
        # a rect's texture: each sample's colour over the mean the emission already holds
        tint = light.texture.at_rect(u, v) / np.where(light.texture.mean > 0.0, light.texture.mean, 1.0) \
            if light.texture is not None and light.kind == RECT else None
        # untinted: the visibility's sums (inside a sphere light the whole hemisphere shines)
        plain = (np.where(inside, math.pi, np.sum(w * cos_n, axis=1)),
                 np.where(inside, math.pi, np.sum(w * cos_n * visible, axis=1)))
        e_cos, e_cos_lit = plain if tint is None else (_sums(w, cos_n, tint), _sums(w, cos_n * visible, tint))
        flat_dirs = dirs.reshape(-1, 3)
        rep = np.repeat(np.arange(len(p)), side)
        lobe = specular_lobe(phong, nn[rep], flat_dirs, vv[rep], exponent[lo:lo + step][rep]).reshape(w.shape)
        spec, spec_lit = _sums(w, lobe, tint), _sums(w, lobe * visible, tint)
        out[lo:lo + step] = radiance * (
            light.diffuse * k_d[lo:lo + step] / math.pi * _tinted(e_cos, e_cos_lit, shadow_color)
            + light.specular * k_s[lo:lo + step] * _tinted(spec, spec_lit, shadow_color))
        diffuse[lo:lo + step], diffuse_lit[lo:lo + step] = plain
    vis = np.where(diffuse > 0.0, diffuse_lit / np.where(diffuse > 0.0, diffuse, 1.0), np.nan)
    return out, vis
