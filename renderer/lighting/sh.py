"""Real spherical harmonics for environment lighting: project, convolve, rotate, evaluate (numpy).

Why: a DomeLight is reduced once to a few SH coefficients per colour channel, from which the
diffuse irradiance of any normal follows in closed form (Ramamoorthi & Hanrahan 2001, "An Efficient
Representation for Irradiance Environment Maps"). Everything here is vectorised over directions and
pixels; the only Python loops run over SH bands or over chunks of rows.

Conventions (docs/sh.md says the same with formulas):

* **Basis.** Real SH without the Condon-Shortley phase, orthonormal on the sphere, as polynomials in
  the world-space Cartesian direction (x, y, z) exactly as Ramamoorthi-Hanrahan write them:
  Y00 = 0.282095, Y1-1 = 0.488603 y, Y10 = 0.488603 z, Y11 = 0.488603 x, Y2-2 = 1.092548 xy,
  Y2-1 = 1.092548 yz, Y20 = 0.315392 (3z^2 - 1), Y21 = 1.092548 xz, Y22 = 0.546274 (x^2 - y^2).
  Band l, index m in -l..l is stored at row l^2 + l + m; bands 0..4 (25 rows) are supported.
  Coefficient sets are float64 arrays of shape ((order+1)^2, 3), one column per RGB channel.
* **Lat-long maps** (UsdLux DomeLight ``latlong``, which follows the OpenEXR latitude-longitude
  convention): H x W x 3, +Y up, the top image row is +Y, the left edge (u = 0) looks along -Z,
  u = 1/4 along +X, the centre (u = 1/2) along +Z, u = 3/4 along -X. Pixel (row j, column i) is
  the cell of polar angle [pi j/H, pi (j+1)/H] and longitude [pi - 2pi (i+1)/W, pi - 2pi i/W],
  sampled at its centre (as a GL texture lookup sees it; OpenEXR's ImfEnvmap instead puts pixel
  centres on the poles, half a pixel away). Direction of longitude phi, polar angle theta:
  (sin(theta) sin(phi), cos(theta), sin(theta) cos(phi)).
* **Rotation.** ``rotate(c, R)`` gives the coefficients of the environment turned by R, i.e. of
  L'(d) = L(R^T d): a DomeLight whose local-to-world rotation is R.
"""
from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..scene.radiometry import _REC709_LUMA as LUMA
from ..limits import FLOAT32_MAX, MAX_SH_ORDER

MAX_ORDER = MAX_SH_ORDER

# Ramamoorthi-Hanrahan's quadratic-form constants (their eq. 13), as the original design uses them.
C1, C2, C3, C4, C5 = 0.429043, 0.511664, 0.743125, 0.886227, 0.247708

# The two tables of the original design, L_lm of the radiance in the basis above, rows in storage
# order (L00, L1-1, L10, L11, L2-2, L2-1, L20, L21, L22), columns RGB.
# Grace Cathedral: Ramamoorthi & Hanrahan 2001, Figure 2 table (printed there to two decimals:
# L00 = .79 .44 .54, ...); the five-digit values are those of R. Rost, "OpenGL Shading Language"
# (2nd ed., 2006), spherical-harmonic lighting shader, which round to the paper's table
# (tests/test_sh.py checks that). Old Town Square: same book and shader, also tabulated in the
# OpenGL Programming Guide (8th ed., Shreiner et al.); cross-checked against several public copies.
PRESETS: dict[str, np.ndarray] = {
    "grace_cathedral": np.array([
        [0.78908, 0.43710, 0.54161],
        [0.39499, 0.34989, 0.60488],
        [-0.33974, -0.18236, -0.26940],
        [-0.29213, -0.05562, 0.00944],
        [-0.11141, -0.05090, -0.12231],
        [-0.26240, -0.22401, -0.47479],
        [-0.15570, -0.09471, -0.14733],
        [0.56014, 0.21444, 0.13915],
        [0.21205, -0.05432, -0.30374],
    ]),
    "old_town_square": np.array([
        [0.871297, 0.875222, 0.864470],
        [0.175058, 0.245335, 0.312891],
        [0.034675, 0.036107, 0.037362],
        [-0.004629, -0.029448, -0.048028],
        [-0.120535, -0.121160, -0.117507],
        [0.003242, 0.003624, 0.007511],
        [-0.028667, -0.024926, -0.020998],
        [-0.077539, -0.086325, -0.091591],
        [-0.161784, -0.191783, -0.219152],
    ]),
}

_BLOCK = 1 << 20  # normal x pixel pairs per block of the brute-force sum (bounds memory)


def count(order: int) -> int:
    """Number of coefficients of bands 0..order."""
    return (order + 1) ** 2


def order_of(coeffs: np.ndarray) -> int:
    """The band limit of a coefficient set; rejects lengths that are not (order+1)^2, order <= 4."""
    n = int(np.shape(coeffs)[0])
    order = math.isqrt(n) - 1
    if count(order) != n or not 0 <= order <= MAX_ORDER:
        raise SceneError(f"{n} SH coefficients is not a full set of bands",
                         hint="give (order+1)^2 RGB triples: 1, 4, 9, 16 or 25")
    return order


def _check_order(order: int) -> None:
    if not 0 <= order <= MAX_ORDER:
        raise SceneError(f"SH order {order} is not supported", hint=f"use 0..{MAX_ORDER}")


def basis(directions: np.ndarray, order: int = 2) -> np.ndarray:
    """Y_lm at unit ``directions`` (..., 3): shape (..., (order+1)^2), storage order l^2 + l + m.

    Built by the associated-Legendre recurrence on z and Re/Im (x + iy)^m, so every band follows
    from one formula instead of a hand-typed table.
    """
    _check_order(order)
    d = np.asarray(directions, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    out = np.empty(d.shape[:-1] + (count(order),))
    xy = x + 1j * y
    power = np.ones_like(xy)  # (x + iy)^m
    for m in range(order + 1):
        # q_l = P_l^m(z) / sin^m(theta) without the Condon-Shortley phase, by the recurrence
        # q_m = (2m-1)!!, q_{m+1} = (2m+1) z q_m, (l-m) q_l = (2l-1) z q_{l-1} - (l+m-1) q_{l-2}.
        q_prev, q = np.zeros_like(z), np.full_like(z, float(np.prod(np.arange(2 * m - 1, 0, -2))))
        for l in range(m, order + 1):
            if l > m:
                q_prev, q = q, ((2 * l - 1) * z * q - (l + m - 1) * q_prev) / (l - m)
            k = math.sqrt((2 * l + 1) / (4 * math.pi) * math.factorial(l - m) / math.factorial(l + m))
            if m == 0:
                out[..., l * l + l] = k * q
            else:
                out[..., l * l + l + m] = math.sqrt(2.0) * k * q * power.real
                out[..., l * l + l - m] = math.sqrt(2.0) * k * q * power.imag
        power = power * xy
    return out


def _fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    y = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - y * y)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=-1)


# --- lat-long geometry ---------------------------------------------------------------------------

def check_latlong(image: np.ndarray, file: str | None = None, where: str | None = None) -> np.ndarray:
    """The map as float64 (H, W, 3), or a SceneError: it must be 2:1, at least 4 x 2, finite."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 3 or img.shape[2] != 3:
        raise SceneError(f"lat-long map has shape {img.shape}, expected (H, W, 3)", file=file,
                         where=where, hint="give an RGB image")
    h, w = img.shape[:2]
    if h < 2 or w != 2 * h:
        raise SceneError(f"lat-long map is {w}x{h} pixels, expected width = 2 x height >= 4",
                         file=file, where=where, hint="latlong maps are 2:1 (e.g. 256x128)")
    bad = ~np.isfinite(img)
    if bad.any():
        row, col, _ = np.argwhere(bad)[0]
        raise SceneError(f"lat-long map has {int(bad.any(axis=2).sum())} pixels with NaN or inf "
                         f"(first at x={col}, y={row})", file=file, where=where,
                         hint="fix the image; Luces rejects non-finite radiance rather than guess")
    return img


def _row_edges(h: int) -> np.ndarray:
    return np.linspace(0.0, math.pi, h + 1)


def latlong_directions(h: int, w: int, rows: slice = slice(None)) -> np.ndarray:
    """Unit directions of the pixel centres, shape (rows, W, 3), in the convention above."""
    theta = (np.arange(h)[rows] + 0.5) * (math.pi / h)
    phi = math.pi - (np.arange(w) + 0.5) * (2.0 * math.pi / w)
    st = np.sin(theta)[:, None]
    return np.stack([st * np.sin(phi), np.broadcast_to(np.cos(theta)[:, None], (theta.size, w)),
                     st * np.cos(phi)], axis=-1)


def solid_angles(h: int, w: int, rows: slice = slice(None)) -> np.ndarray:
    """Exact solid angle of each pixel cell, (rows, W): (2pi/W) (cos theta_top - cos theta_bottom).

    The integral of sin(theta) over the row, not sin(theta_centre) dtheta dphi; the full map sums
    to 4 pi up to rounding.
    """
    c = np.cos(_row_edges(h))
    band = (c[:-1] - c[1:])[rows] * (2.0 * math.pi / w)
    return np.repeat(band[:, None], w, axis=1)


def _trig_integral(p: int, q: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Exact integral of sin^p(t) cos^q(t) over [lo, hi]: the integrand is a trigonometric
    polynomial of degree p + q, whose Fourier coefficients 16 samples give exactly."""
    n = 16
    t = np.arange(n) * (2.0 * math.pi / n)
    f = np.fft.rfft(np.sin(t) ** p * np.cos(t) ** q) / n
    k = np.arange(1, p + q + 1)
    a, b = 2.0 * f[k].real, -2.0 * f[k].imag  # f(t) = f0 + sum a_k cos(kt) + b_k sin(kt)
    lo, hi = np.asarray(lo)[..., None], np.asarray(hi)[..., None]
    return (f[0].real * (hi - lo)[..., 0]
            + ((a * (np.sin(k * hi) - np.sin(k * lo)) - b * (np.cos(k * hi) - np.cos(k * lo))) / k).sum(-1))


def _monomials(order: int) -> list[tuple[int, int, int]]:
    """Exponents (a, b, c) of x^a y^b z^c, homogeneous of degree order and order - 1: on the unit
    sphere they span exactly the (order+1)^2 harmonics of bands 0..order."""
    return [(a, b, deg - a - b) for deg in (order, order - 1) if deg >= 0
            for a in range(deg + 1) for b in range(deg - a + 1)]


@lru_cache(maxsize=MAX_ORDER + 1)
def _basis_in_monomials(order: int) -> np.ndarray:
    """T with Y_k = sum_mu T[mu, k] monomial_mu on the sphere (a square, well-posed solve)."""
    p = _fibonacci_sphere(64)
    mono = np.stack([p[:, 0] ** a * p[:, 1] ** b * p[:, 2] ** c for a, b, c in _monomials(order)], -1)
    return np.linalg.lstsq(mono, basis(p, order), rcond=None)[0]


def project(image: np.ndarray, order: int = 2) -> np.ndarray:
    """SH coefficients of a lat-long radiance map: sum over pixels of L times the exact integral of
    Y_lm over the pixel's cell (a pixel is its cell's mean radiance).

    A constant map therefore projects exactly at any size, and the band-0 weights are the exact
    solid angles. The cell integrals separate: x^a y^b z^c = sin^(a+c)(theta) cos^b(theta) *
    sin^a(phi) cos^c(phi), so each costs one exact 1-D integral per row and per column.
    """
    _check_order(order)
    img = check_latlong(image)
    h, w = img.shape[:2]
    theta = _row_edges(h)
    phi = math.pi - np.arange(w + 1) * (2.0 * math.pi / w)  # decreasing left to right
    mono = _monomials(order)
    rows = np.stack([_trig_integral(a + c + 1, b, theta[:-1], theta[1:]) for a, b, c in mono], -1)
    cols = np.stack([_trig_integral(a, c, phi[1:], phi[:-1]) for a, b, c in mono], -1)
    per_row = np.transpose(img, (0, 2, 1)) @ cols  # (h, 3, monomials)
    moments = np.einsum("jm,jcm->mc", rows, per_row)
    return _basis_in_monomials(order).T @ moments


def lambert(l: int) -> float:
    """A_l: the clamped-cosine kernel's band-l factor (pi, 2pi/3, pi/4, 0, -pi/24, ...)."""
    if l == 0:
        return math.pi
    if l == 1:
        return 2.0 * math.pi / 3.0
    if l % 2:
        return 0.0
    return (2.0 * math.pi * (-1) ** (l // 2 - 1) / ((l + 2) * (l - 1))
            * math.factorial(l) / (2 ** l * math.factorial(l // 2) ** 2))


def _per_coefficient(factors: list[float], coeffs: np.ndarray) -> np.ndarray:
    order = order_of(coeffs)
    scale = np.repeat(np.asarray(factors[:order + 1]), [2 * l + 1 for l in range(order + 1)])
    return np.asarray(coeffs, dtype=np.float64) * scale[:, None]


def convolve_lambert(coeffs: np.ndarray) -> np.ndarray:
    """Irradiance coefficients E_lm = A_l L_lm (Funk-Hecke with the clamped cosine)."""
    return _per_coefficient([lambert(l) for l in range(MAX_ORDER + 1)], coeffs)


def window(coeffs: np.ndarray, kind: str = "hanning", width: float | None = None) -> np.ndarray:
    """Damp high bands against ringing (Sloan, "Stupid SH Tricks"); width defaults to order + 1.

    hanning: w_l = (1 + cos(pi l / width)) / 2;  lanczos: w_l = sinc(l / width)  (w_l = 0 beyond).
    """
    order = order_of(coeffs)
    width = float(order + 1 if width is None else width)
    t = np.arange(MAX_ORDER + 1) / width
    if kind == "hanning":
        factors = (1.0 + np.cos(math.pi * t)) / 2.0
    elif kind == "lanczos":
        factors = np.sinc(t)
    else:
        raise SceneError(f"unknown SH window '{kind}'", hint="use 'hanning' or 'lanczos'")
    return _per_coefficient(list(np.where(t < 1.0, factors, 0.0)), coeffs)


def evaluate(coeffs: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The function a coefficient set represents, at ``directions`` (..., 3) -> (..., 3)."""
    return basis(directions, order_of(coeffs)) @ np.asarray(coeffs, dtype=np.float64)


def irradiance(coeffs: np.ndarray, normals: np.ndarray, clamp: bool = True) -> np.ndarray:
    """Irradiance E(n) = sum A_l L_lm Y_lm(n) from radiance coefficients, any order <= 4.

    ``clamp`` cuts the negative values a truncated series gives opposite bright sources.
    """
    e = evaluate(convolve_lambert(coeffs), normals)
    return np.maximum(e, 0.0) if clamp else e


def peak_bound(coeffs: np.ndarray) -> np.ndarray:
    """Per channel, an upper bound of |L(d)| and of |E(n)| over the whole sphere.

    By the addition theorem sum_m Y_lm^2 = (2l+1)/(4 pi), so |Y_lm| <= sqrt((2l+1)/(4 pi)); with
    A_l <= pi, sum_l max(1, |A_l|) sqrt((2l+1)/(4 pi)) sum_m |c_lm| bounds both. Inputs past
    float64 give inf (no warning): callers compare the bound with a limit."""
    order = order_of(coeffs)
    weights = np.repeat([max(1.0, abs(lambert(l))) * math.sqrt((2 * l + 1) / (4 * math.pi))
                         for l in range(order + 1)], [2 * l + 1 for l in range(order + 1)])
    with np.errstate(over="ignore", invalid="ignore"):
        bound = weights @ np.abs(np.asarray(coeffs, dtype=np.float64))
    return np.where(np.isnan(bound), np.inf, bound)


def _nine(coeffs: np.ndarray) -> np.ndarray:
    c = np.asarray(coeffs, dtype=np.float64)
    if order_of(c) != 2 or c.shape[1:] != (3,):
        raise SceneError(f"expected 9 RGB SH coefficients, got shape {c.shape}",
                         hint="the quadratic form and the shader use bands 0..2")
    return c


def irradiance_quadratic(coeffs: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Ramamoorthi-Hanrahan eq. 13 with c1..c5, as the original design's shader evaluates it."""
    L = _nine(coeffs)
    n = np.asarray(normals, dtype=np.float64)
    x, y, z = (n[..., i, None] for i in range(3))
    return (C1 * L[8] * (x * x - y * y) + C3 * L[6] * z * z + C4 * L[0] - C5 * L[6]
            + 2.0 * C1 * (L[4] * x * y + L[7] * x * z + L[5] * y * z)
            + 2.0 * C2 * (L[3] * x + L[1] * y + L[2] * z))


def irradiance_matrices(coeffs: np.ndarray) -> np.ndarray:
    """Per-channel symmetric 4x4 M with E(n) = (n, 1)^T M (n, 1): shape (3, 4, 4), RGB order."""
    L = _nine(coeffs).T  # (3, 9)
    m = np.empty((3, 4, 4))
    m[:, 0] = np.stack([C1 * L[:, 8], C1 * L[:, 4], C1 * L[:, 7], C2 * L[:, 3]], axis=-1)
    m[:, 1] = np.stack([C1 * L[:, 4], -C1 * L[:, 8], C1 * L[:, 5], C2 * L[:, 1]], axis=-1)
    m[:, 2] = np.stack([C1 * L[:, 7], C1 * L[:, 5], C3 * L[:, 6], C2 * L[:, 2]], axis=-1)
    m[:, 3] = np.stack([C2 * L[:, 3], C2 * L[:, 1], C2 * L[:, 2], C4 * L[:, 0] - C5 * L[:, 6]], axis=-1)
    return m


def pack_std140(coeffs: np.ndarray) -> bytes:
    """9 RGB radiance coefficients as GLSL ``layout(std140) uniform SH { vec4 L[9]; }``.

    std140 gives an array of vec4 a 16-byte stride: coefficient k is at byte 16 k as
    (r, g, b, 0) float32, 144 bytes in all, in storage order L00, L1-1, L10, L11, L2-2, ...
    """
    block = np.zeros((9, 4), dtype=np.float32)
    block[:, :3] = _nine(coeffs)
    return block.tobytes()


# --- rotation ------------------------------------------------------------------------------------

_ROTATION_SAMPLES = _fibonacci_sphere(64)


def rotation_matrix(rotation: np.ndarray, order: int = 2) -> np.ndarray:
    """Block-diagonal D with rotate(c, R) = D @ c, band by band.

    Each band is closed under rotation, so D_l solves Y_l(P) D_l = Y_l(R^T P) exactly (least
    squares on 64 fixed directions P, which only has to be well conditioned): exact to rounding.
    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6):
        raise SceneError("SH rotation is not an orthonormal 3x3 matrix",
                         hint="take the rotation part of the DomeLight transform (no scale or shear)")
    y_fixed = basis(_ROTATION_SAMPLES, order)
    y_turned = basis(_ROTATION_SAMPLES @ r, order)  # rows are R^T p
    d = np.zeros((count(order), count(order)))
    for l in range(order + 1):
        band = slice(l * l, (l + 1) ** 2)
        d[band, band] = np.linalg.lstsq(y_fixed[:, band], y_turned[:, band], rcond=None)[0]
    return d


def rotate(coeffs: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Coefficients of L'(d) = L(R^T d): the environment turned by ``rotation``."""
    return rotation_matrix(rotation, order_of(coeffs)) @ np.asarray(coeffs, dtype=np.float64)


# --- brute force and sun extraction --------------------------------------------------------------

def brute_force_irradiance(image: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """E(n) = sum over pixels of L max(n.d, 0) dOmega (centre directions, exact cell solid
    angles): the reference SH irradiance is measured against."""
    img = check_latlong(image)
    h, w = img.shape[:2]
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((n.shape[0], 3))
    step = max(1, _BLOCK // max(1, n.shape[0] * w))
    for r0 in range(0, h, step):
        rows = slice(r0, min(h, r0 + step))
        dirs = latlong_directions(h, w, rows).reshape(-1, 3)
        weighted = img[rows].reshape(-1, 3) * solid_angles(h, w, rows).reshape(-1, 1)
        out += np.maximum(n @ dirs.T, 0.0) @ weighted
    return out.reshape(np.shape(normals)[:-1] + (3,))


@dataclass(frozen=True)
class Sun:
    """A DistantLight standing in for the sun cut out of an environment map.

    ``direction`` points from the scene towards the sun (the light's +Z; it shines along -Z);
    ``irradiance`` is E at normal incidence (RGB); ``solid_angle`` in sr; ``angle`` is the full
    apparent diameter in degrees (UsdLux ``inputs:angle``), from solid_angle = 2pi (1 - cos(angle/2)).
    """

    direction: np.ndarray
    irradiance: np.ndarray
    solid_angle: float
    angle: float


def extract_sun(image: np.ndarray, threshold: float = 0.05,
                max_radius: float = 10.0) -> tuple[Sun, np.ndarray]:
    """Cut the brightest source out of a lat-long map: (sun, residual map).

    The sun is every pixel within ``max_radius`` degrees of the brightest pixel whose luminance is
    at least ``threshold`` times the peak. Those pixels are refilled with the mean of the ring of
    pixels around them (up to twice the sun's radius plus a pixel), and their excess over that
    background becomes the DistantLight, so the residual map plus the light keep the map's energy
    (but for channels of sun pixels below the background). A map with no pixel brighter than its
    surroundings has no sun to extract: a SceneError.
    """
    img = check_latlong(image)
    h, w = img.shape[:2]
    dirs = latlong_directions(h, w)
    omega = solid_angles(h, w)
    lum = img @ LUMA
    peak = np.unravel_index(np.argmax(lum), lum.shape)
    cos_to_peak = dirs @ dirs[peak]
    near = cos_to_peak >= math.cos(math.radians(max_radius))
    mask = near & (lum >= threshold * lum[peak])
    radius = math.acos(float(np.clip(cos_to_peak[mask].min(), -1.0, 1.0)))
    ring_radius = 2.0 * radius + math.pi / h
    ring = (cos_to_peak >= math.cos(ring_radius)) & ~mask
    background = img[ring].mean(axis=0) if ring.any() else np.zeros(3)
    excess = np.maximum(img[mask] - background, 0.0) * omega[mask][:, None]
    weights = excess @ LUMA
    if not weights.sum() > 1e-6 * float(lum[mask] @ omega[mask]):  # nothing stands out
        raise SceneError("environment map has no source brighter than its surroundings",
                         hint="leave luces:sh:extractSun off for this map")
    centroid = (dirs[mask] * weights[:, None]).sum(axis=0)
    direction = centroid / np.linalg.norm(centroid)
    solid_angle = float(omega[mask].sum())
    residual = img.copy()
    residual[mask] = background
    sun = Sun(direction=direction,
              irradiance=(excess * (dirs[mask] @ direction)[:, None]).sum(axis=0),
              solid_angle=solid_angle,
              angle=math.degrees(2.0 * math.acos(1.0 - solid_angle / (2.0 * math.pi))))
    return sun, residual


# --- presets, authored coefficients, disk cache --------------------------------------------------

def preset(name: str, where: str | None = None, file: str | None = None) -> np.ndarray:
    """A bundled coefficient table by name ('grace_cathedral', 'old_town_square'; case, spaces and
    dashes are ignored)."""
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    if key not in PRESETS:
        raise SceneError(f"unknown SH preset '{name}'", file=file, where=where,
                         hint="use one of: " + ", ".join(sorted(PRESETS)))
    return PRESETS[key].copy()


def coefficients_from_list(values, where: str | None = None, file: str | None = None) -> np.ndarray:
    """Authored coefficients (``luces:sh:coefficients`` or JSON) as an (n, 3) array.

    Accepts RGB triples or a flat list of 3n numbers, n = (order+1)^2, in storage order.
    """
    try:
        flat = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise SceneError(f"SH coefficients are not numbers ({exc})", file=file, where=where,
                         hint="give RGB triples, e.g. 9 of them for bands 0..2") from None
    n = flat.size // 3
    if flat.size % 3 or n == 0 or count(math.isqrt(n) - 1) != n or math.isqrt(n) - 1 > MAX_ORDER:
        raise SceneError(f"{flat.size} numbers are not a whole set of SH coefficients", file=file,
                         where=where, hint="give 9 RGB triples (27 numbers) for bands 0..2, or "
                                           "1, 4, 16 or 25 triples")
    if not np.isfinite(flat).all():
        raise SceneError("SH coefficients contain NaN or inf", file=file, where=where,
                         hint="give finite numbers")
    if np.abs(flat).max() > FLOAT32_MAX:
        raise SceneError(f"an SH coefficient ({np.abs(flat).max():.3g}) is past 32-bit float range (3.4e38)",
                         file=file, where=where, hint="SH coefficients are radiance in nits: scale them down")
    return flat.reshape(n, 3)


def cache_dir() -> Path:
    """Where projections are cached: $LUCES_CACHE_DIR/sh, else $XDG_CACHE_HOME/luces/sh, else
    ~/.cache/luces/sh. LUCES_CACHE_DIR is the root of all Luces caches."""
    root = os.environ.get("LUCES_CACHE_DIR")
    if root:
        return Path(root) / "sh"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg or Path.home() / ".cache") / "luces" / "sh"


def projection_key(image: np.ndarray, order: int) -> str:
    """sha256 over the pixels (shape, dtype, bytes), the order and the projection's convention."""
    pixels = np.ascontiguousarray(image)
    digest = hashlib.sha256(f"luces-sh-latlong-v1 {pixels.shape} {pixels.dtype.str} {order}".encode())
    digest.update(pixels.tobytes())
    return digest.hexdigest()


def project_cached(image: np.ndarray, order: int = 2, folder: Path | None = None) -> np.ndarray:
    """``project`` through a disk cache of .npy files keyed by content hash.

    Long sequences and re-renders pay the projection once. A cache file that cannot be used (empty,
    truncated, corrupt, of another shape or type, non-finite, a folder) is a cache miss: the
    projection is recomputed and the file replaced. Files are written to a temporary name and
    renamed into place, so a reader never sees half a file.
    """
    folder = Path(folder) if folder is not None else cache_dir()
    path = folder / f"{projection_key(image, order)}.npy"
    try:
        cached = np.load(path, allow_pickle=False)
        if (isinstance(cached, np.ndarray) and cached.dtype.kind == "f" and cached.shape == (count(order), 3)
                and np.isfinite(cached).all()):
            return cached.astype(np.float64)
    except (OSError, ValueError, EOFError):  # np.load's errors for unreadable, empty and corrupt files
        pass
    coeffs = project(image, order)
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npy.tmp")
        with os.fdopen(fd, "wb") as handle:
            np.save(handle, coeffs)
        os.replace(tmp, path)
    except OSError:  # a read-only or full cache folder only costs speed
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return coeffs
