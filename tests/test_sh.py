"""Spherical harmonics (renderer/lighting/sh.py) and environment maps (renderer/lighting/envmap.py) against closed forms.

Run with -s to see the measured errors (they are quoted in docs/sh.md).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from renderer.lighting import envmap, sh
from renderer.errors import SceneError

ROOT = Path(__file__).resolve().parents[1]
ENV = ROOT / "scenes" / "env"
RNG = np.random.default_rng(4)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_rotation() -> np.ndarray:
    q, r = np.linalg.qr(RNG.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _rgb(values: np.ndarray) -> np.ndarray:
    return np.repeat(np.asarray(values)[..., None], 3, axis=-1)


def _write(path: Path, pixels: np.ndarray, fmt=oiio.FLOAT) -> Path:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels), oiio.geterror()
    out.close()
    return path


NORMALS = sh._fibonacci_sphere(512)  # >= 256 normals, evenly spread


# --- basis -------------------------------------------------------------------------------------

def test_basis_matches_ramamoorthi_hanrahan_constants():
    d = _unit(RNG.normal(size=(64, 3)))
    x, y, z = d.T
    table = np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x,
                      1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1),
                      1.092548 * x * z, 0.546274 * (x * x - y * y)], axis=-1)
    assert np.abs(sh.basis(d, 2) - table).max() < 1e-6  # the table is rounded to 6 digits


def test_basis_is_orthonormal_through_band_4():
    # Gauss-Legendre in z times a uniform grid in phi integrates degree <= 8 polynomials exactly.
    z, wz = np.polynomial.legendre.leggauss(10)
    phi = (np.arange(20) + 0.5) * (2 * math.pi / 20)
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1 - zz * zz)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), zz], axis=-1).reshape(-1, 3)
    w = np.repeat(wz, 20) * (2 * math.pi / 20)
    y = sh.basis(d, 4)
    assert y.shape == (200, 25)
    assert np.abs(y.T @ (y * w[:, None]) - np.eye(25)).max() < 1e-12


# --- lat-long geometry and projection ----------------------------------------------------------

@pytest.mark.parametrize("h", [2, 3, 7, 64, 512])
def test_solid_angles_are_exact_cells_summing_to_4pi(h):
    omega = sh.solid_angles(h, 2 * h)
    assert abs(omega.sum() - 4 * math.pi) < 1e-12
    edges = np.linspace(0, math.pi, h + 1)
    rows = (2 * math.pi / (2 * h)) * (np.cos(edges[:-1]) - np.cos(edges[1:]))
    assert np.allclose(omega, rows[:, None], rtol=1e-14, atol=0)


def test_latlong_orientation_follows_usdlux_openexr():
    d = sh.latlong_directions(4, 8)  # columns are centred at u = (i + 0.5) / 8
    assert d[0, 0, 1] > 0.9 * math.cos(math.pi / 8)  # top row looks up (+Y)
    assert np.allclose(d[1:3, 3:5].mean(axis=(0, 1)) / np.linalg.norm(d[1:3, 3:5].mean(axis=(0, 1))),
                       [0, 0, 1])  # centre of the image: +Z
    assert np.allclose(_unit(d[1:3, 1:3].mean(axis=(0, 1))), [1, 0, 0])  # u = 1/4: +X
    assert np.allclose(_unit(d[1:3, [0, 7]].mean(axis=(0, 1))), [0, 0, -1])  # seam u = 0: -Z


def _latlong(fn, h=512) -> np.ndarray:
    return _rgb(fn(sh.latlong_directions(h, 2 * h)))


def _report(name: str, error: float) -> None:
    print(f"\n{name}: max |error| = {error:.2e}")


def test_projection_of_constant_environment():
    c = sh.project(_latlong(lambda d: np.full(d.shape[:-1], 2.5), h=4), order=4)  # exact at any size
    expected = np.zeros((25, 3))
    expected[0] = 2.5 * math.sqrt(4 * math.pi)
    _report("constant (8x4 map)", np.abs(c - expected).max())
    assert np.abs(c - expected).max() < 1e-12


def test_projection_of_band1_lobe():
    a = _unit([0.3, -0.5, 0.8])
    c = sh.project(_latlong(lambda d: 1.0 + d @ a), order=4)
    expected = np.zeros(25)
    expected[0] = math.sqrt(4 * math.pi)
    expected[1:4] = 4 * math.pi / 3 * sh.basis(a, 1)[1:]  # int (a.d) Y_1m = 4pi/3 Y_1m(a)
    _report("band-1 lobe", np.abs(c - expected[:, None]).max())
    assert np.abs(c - expected[:, None]).max() < 1e-5


def test_projection_of_clamped_cosine_is_lambert_times_basis():
    # Funk-Hecke: max(a.d, 0) has coefficients A_l Y_lm(a) (A3 = 0: odd bands above 1 vanish).
    a = _unit([-0.2, 0.9, 0.4])
    c = sh.project(_latlong(lambda d: np.maximum(d @ a, 0.0)), order=4)
    expected = sh.convolve_lambert(_rgb(sh.basis(a, 4)))
    _report("clamped cosine", np.abs(c - expected).max())
    assert np.abs(c - expected).max() < 1e-5


# --- Lambert convolution and irradiance --------------------------------------------------------

def test_lambert_factors():
    assert [sh.lambert(l) for l in range(5)] == pytest.approx(
        [math.pi, 2 * math.pi / 3, math.pi / 4, 0.0, -math.pi / 24], abs=1e-15)


def test_constant_environment_irradiance_is_pi_l():
    c = np.zeros((9, 3))
    c[0] = np.array([0.5, 1.0, 2.0]) * math.sqrt(4 * math.pi)
    assert np.allclose(sh.irradiance(c, NORMALS), math.pi * np.array([0.5, 1.0, 2.0]), rtol=1e-14)


@pytest.mark.parametrize("name", sorted(sh.PRESETS))
def test_general_formula_quadratic_form_and_matrix_agree(name):
    c = sh.preset(name)
    general = sh.irradiance(c, NORMALS, clamp=False)
    quadratic = sh.irradiance_quadratic(c, NORMALS)
    # c1..c5 are printed to six digits, so the two agree to about 1e-6 of the largest term.
    assert np.abs(general - quadratic).max() < 2e-6 * np.abs(c).max()
    homogeneous = np.concatenate([NORMALS, np.ones((len(NORMALS), 1))], axis=1)
    m = sh.irradiance_matrices(c)
    assert np.allclose(m, np.transpose(m, (0, 2, 1)))
    via_matrix = np.einsum("ni,cij,nj->nc", homogeneous, m, homogeneous)
    assert np.abs(via_matrix - quadratic).max() < 1e-13


def test_std140_block_is_nine_vec4():
    c = sh.preset("grace_cathedral")
    block = sh.pack_std140(c)
    assert len(block) == 144
    vec4 = np.frombuffer(block, dtype=np.float32).reshape(9, 4)
    assert np.array_equal(vec4[:, :3], c.astype(np.float32)) and not vec4[:, 3].any()


def _errors(estimate: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    rel = np.abs(estimate - reference) / reference
    return float(rel.max()), float(rel.mean())


@pytest.mark.parametrize("name", ["sky", "studio"])
def test_nine_coefficients_against_brute_force_on_smooth_maps(name):
    image = envmap.read_latlong(ENV / f"{name}.exr")
    reference = sh.brute_force_irradiance(image, NORMALS)
    worst, mean = _errors(sh.irradiance(sh.project(image, 2), NORMALS), reference)
    print(f"\n{name}.exr, 9 coefficients vs brute force at {len(NORMALS)} normals: "
          f"max rel {worst:.2e}, mean rel {mean:.2e}")
    assert worst < 0.09 and mean < 0.03  # Ramamoorthi-Hanrahan: < 9% worst case, 3% on average


def test_sun_extraction_lowers_the_error_on_the_sun_sky():
    image = envmap.read_latlong(ENV / "sun_sky.exr")
    reference = sh.brute_force_irradiance(image, NORMALS)
    plain = _errors(sh.irradiance(sh.project(image, 2), NORMALS), reference)
    sun, residual = sh.extract_sun(image)
    fused = sh.irradiance(sh.project(residual, 2), NORMALS) \
        + np.maximum(NORMALS @ sun.direction, 0)[:, None] * sun.irradiance
    extracted = _errors(fused, reference)
    print(f"\nsun_sky.exr, 9 coefficients: max rel {plain[0]:.3f}, mean rel {plain[1]:.3f}; "
          f"with sun extraction: max rel {extracted[0]:.3f}, mean rel {extracted[1]:.4f}")
    assert extracted[0] < plain[0] / 10 and extracted[1] < plain[1] / 100
    assert extracted[1] < 0.01


# --- sun extraction ----------------------------------------------------------------------------

def _make_envmaps():
    sys.path.insert(0, str(ROOT / "scenes"))
    try:
        import make_envmaps
    finally:
        sys.path.pop(0)
    return make_envmaps


def test_extract_sun_finds_the_procedural_sun():
    maps = _make_envmaps()
    image = envmap.read_latlong(ENV / "sun_sky.exr")
    sun, residual = sh.extract_sun(image)
    dirs = sh.latlong_directions(*image.shape[:2])
    disk = dirs @ maps.SUN_DIRECTION >= math.cos(math.radians(maps.SUN_RADIUS_DEG))
    omega = sh.solid_angles(*image.shape[:2])
    assert math.degrees(math.acos(sun.direction @ maps.SUN_DIRECTION)) < 0.5
    assert sun.solid_angle == pytest.approx(omega[disk].sum(), rel=1e-12)  # exactly the disk pixels
    assert sun.angle == pytest.approx(2 * maps.SUN_RADIUS_DEG, abs=0.5)
    assert np.allclose(sun.irradiance, maps.SUN_RADIANCE * omega[disk].sum(), rtol=0.01)
    assert residual.max() <= image[~disk].max() + 1e-12 and np.array_equal(residual[~disk], image[~disk])


def test_extract_sun_refuses_a_map_without_a_sun():
    for image in (np.zeros((8, 16, 3)), np.full((8, 16, 3), 0.7)):
        with pytest.raises(SceneError, match="no source brighter than its surroundings"):
            sh.extract_sun(image)


# --- rotation ----------------------------------------------------------------------------------

def test_rotated_coefficients_represent_the_rotated_function():
    c = RNG.normal(size=(25, 3))
    r = _random_rotation()
    d = _unit(RNG.normal(size=(300, 3)))
    assert np.abs(sh.evaluate(sh.rotate(c, r), d) - sh.evaluate(c, d @ r)).max() < 1e-10  # L(R^T d)
    d1, d2 = sh.rotation_matrix(r, 4), sh.rotation_matrix(_random_rotation(), 4)
    assert np.abs(d1 @ d1.T - np.eye(25)).max() < 1e-12
    assert np.abs((d1 @ d2) @ (d1 @ d2).T - np.eye(25)).max() < 1e-12


def test_rotating_the_map_is_rotating_the_coefficients():
    # Rolling a lat-long map right by W/4 columns turns the environment by -90 degrees about +Y.
    image = envmap.read_latlong(ENV / "sun_sky.exr")
    turned = np.roll(image, image.shape[1] // 4, axis=1)
    a = -math.pi / 2
    r = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    expected = sh.rotate(sh.project(image, 4), r)
    assert np.abs(sh.project(turned, 4) - expected).max() < 1e-10 * np.abs(expected).max()


def test_rotation_composes():
    r1, r2 = _random_rotation(), _random_rotation()
    assert np.abs(sh.rotation_matrix(r1 @ r2, 4) - sh.rotation_matrix(r1, 4) @ sh.rotation_matrix(r2, 4)
                  ).max() < 1e-12


# --- windowing, clamping -----------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["hanning", "lanczos"])
def test_window_reduces_ringing_of_a_sun(kind):
    image = envmap.read_latlong(ENV / "sun_sky.exr")
    c = sh.project(image, 4)
    dirs = sh.latlong_directions(64, 128)
    plain, windowed = (sh.evaluate(x, dirs) @ sh.LUMA for x in (c, sh.window(c, kind)))
    assert windowed.min() / windowed.max() > 0.5 * plain.min() / plain.max()  # less negative overshoot
    factors = sh.window(np.ones((25, 3)), kind)[[0, 1, 4, 9, 16], 0]
    expected = {"hanning": (1 + np.cos(np.pi * np.arange(5) / 5)) / 2, "lanczos": np.sinc(np.arange(5) / 5)}
    assert np.allclose(factors, expected[kind], rtol=1e-15)
    assert sh.window(c, kind)[0, 0] == c[0, 0]  # the mean (band 0) is kept


def test_clamping_removes_negative_irradiance():
    c = sh.project(envmap.read_latlong(ENV / "sun_sky.exr"), 2)
    raw = sh.irradiance(c, NORMALS, clamp=False)
    assert raw.min() < 0  # a 10^4 sun rings below zero on the far side
    clamped = sh.irradiance(c, NORMALS)
    assert clamped.min() == 0 and np.array_equal(clamped[raw > 0], raw[raw > 0])


# --- presets, authored coefficients ------------------------------------------------------------

# Ramamoorthi & Hanrahan 2001, Figure 2, Grace Cathedral, as printed (two decimals).
_GRACE_PAPER = [(.79, .44, .54), (.39, .35, .60), (-.34, -.18, -.27), (-.29, -.06, .01),
                (-.11, -.05, -.12), (-.26, -.22, -.47), (-.16, -.09, -.15), (.56, .21, .14),
                (.21, -.05, -.30)]


def test_presets_are_nine_rgb_triples_and_grace_matches_the_paper():
    for name in sh.PRESETS:
        assert sh.preset(name).shape == (9, 3)
    assert np.abs(sh.preset("Grace Cathedral") - np.array(_GRACE_PAPER)).max() <= 0.005 + 1e-12
    assert sh.preset("old-town-square")[0] == pytest.approx([0.871297, 0.875222, 0.864470])
    with pytest.raises(SceneError, match="unknown SH preset 'uffizi'") as err:
        sh.preset("uffizi", where="/World/Dome")
    assert "grace_cathedral" in str(err.value) and "/World/Dome" in str(err.value)


def test_authored_coefficients():
    triples = sh.preset("grace_cathedral").tolist()
    assert np.array_equal(sh.coefficients_from_list(triples), np.array(triples))
    flat = sum(triples, [])
    assert sh.coefficients_from_list(flat[:3]).shape == (1, 3)
    for bad in (flat[:24], flat + [0.0, 0.0, 0.0], flat[:26], [], list(range(26 * 3))):
        with pytest.raises(SceneError, match="not a whole set of SH coefficients") as err:
            sh.coefficients_from_list(bad, where="/World/Dome.luces:sh:coefficients")
        assert "/World/Dome.luces:sh:coefficients" in str(err.value)
    with pytest.raises(SceneError, match="NaN"):
        sh.coefficients_from_list(flat[:-1] + [float("nan")])
    with pytest.raises(SceneError, match="not numbers"):
        sh.coefficients_from_list(["a"] * 27)
    with pytest.raises(SceneError, match="not a full set of bands"):
        sh.irradiance(np.zeros((8, 3)), NORMALS)
    with pytest.raises(SceneError, match="expected 9 RGB"):
        sh.irradiance_quadratic(np.zeros((16, 3)), NORMALS)


# --- environment files -------------------------------------------------------------------------

def test_reads_hdr_and_decodes_8bit_srgb(tmp_path):
    rgb = np.array([0.0, 0.5, 1.0, 4.0], dtype=np.float32)[None, :, None].repeat(2, 0).repeat(3, 2)
    hdr = envmap.read_latlong(_write(tmp_path / "probe.hdr", rgb))
    assert np.allclose(hdr, rgb, rtol=0.01)  # RGBE keeps ~1% precision
    codes = np.array([0, 10, 128, 255], dtype=np.uint8)[None, :, None].repeat(2, 0).repeat(3, 2)
    for ext in ("png", "jpg"):
        linear = envmap.read_latlong(_write(tmp_path / f"probe.{ext}", codes, oiio.UINT8))
        if ext == "png":  # lossless: exact sRGB decoding
            v = codes / 255.0
            expected = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
            assert np.allclose(linear, expected, rtol=1e-6, atol=1e-12)  # float32 read
            assert linear[0, 2, 0] == pytest.approx(0.2158605, abs=1e-6)  # code 128
        else:
            assert linear[0, 2, 0] == pytest.approx(0.2158605, abs=0.02)
    grey = envmap.read_latlong(_write(tmp_path / "grey.exr", np.full((4, 8, 1), 0.25, np.float32)))
    assert grey.shape == (4, 8, 3) and np.all(grey == 0.25)


def test_bad_environment_files(tmp_path):
    with pytest.raises(SceneError, match="not found") as err:
        envmap.read_latlong(tmp_path / "missing.exr", where="/World/Dome")
    assert "missing.exr" in str(err.value) and "/World/Dome" in str(err.value)
    garbage = tmp_path / "garbage.exr"
    garbage.write_bytes(b"not an image" * 8)
    with pytest.raises(SceneError, match="cannot be read") as err:
        envmap.read_latlong(garbage)
    assert "garbage.exr" in str(err.value)
    nan = np.ones((8, 16, 3), np.float32)
    nan[3, 5, 1] = np.nan
    nan[6, 2, 0] = np.inf
    with pytest.raises(SceneError, match=r"2 pixels with NaN or inf \(first at x=5, y=3\)") as err:
        envmap.read_latlong(_write(tmp_path / "nan.exr", nan))
    assert "nan.exr" in str(err.value)
    for name, shape in (("one.exr", (1, 1, 3)), ("square.exr", (16, 16, 3)), ("tall.exr", (16, 8, 3)),
                        ("strip.exr", (1, 2, 3))):
        with pytest.raises(SceneError, match="expected width = 2 x height") as err:
            envmap.read_latlong(_write(tmp_path / name, np.ones(shape, np.float32)))
        assert name in str(err.value)


# --- disk cache --------------------------------------------------------------------------------

def test_projection_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LUCES_CACHE_DIR", str(tmp_path))
    image = envmap.read_latlong(ENV / "studio.exr").astype(np.float32)
    fresh = sh.project(image, 2)
    assert np.array_equal(sh.project_cached(image, 2), fresh)
    path = tmp_path / "sh" / f"{sh.projection_key(image, 2)}.npy"
    assert np.array_equal(np.load(path), fresh)
    np.save(path, np.full((9, 3), 7.0))  # a second call must read the file, not recompute
    assert np.all(sh.project_cached(image, 2) == 7.0)
    assert sh.projection_key(image, 4) != sh.projection_key(image, 2)
    assert sh.projection_key(image.astype(np.float64), 2) != sh.projection_key(image, 2)
    path.write_bytes(b"corrupt")  # an unreadable entry is recomputed and replaced
    assert np.array_equal(sh.project_cached(image, 2), fresh) and np.array_equal(np.load(path), fresh)
    assert sorted(p.name for p in (tmp_path / "sh").iterdir()) == [path.name]  # no temp files left


def test_cache_folder_resolution(tmp_path, monkeypatch):
    monkeypatch.setenv("LUCES_CACHE_DIR", str(tmp_path / "root"))
    assert sh.cache_dir() == tmp_path / "root" / "sh"
    monkeypatch.delenv("LUCES_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert sh.cache_dir() == tmp_path / "xdg" / "luces" / "sh"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert sh.cache_dir() == tmp_path / "home" / ".cache" / "luces" / "sh"
