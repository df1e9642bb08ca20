"""Area lights shaded as areas (docs/radiometry.md, "Area lights"), rendered for real on EGL.

Closed forms: a rect light on a Lambertian floor against Lambert's polygon formula (every pixel
within 1%, also with the rect partly below the floor's horizon), a sphere light against its exact
form factor (also partly below the horizon). Disk and cylinder lights against the ray-cast
reference's area sampling (1% mean), Blinn-Phong specular from a rect and a sphere light against the
reference (relative RMSE and energy ratio, the bounds of docs/radiometry.md), and ``normalize`` on
and off.
"""
from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import assert_close, camera, ground, light, material, plane_points, render, translate, write_stage
from renderer.errors import SceneError
from renderer.io.usd import load_usd
from renderer.reference import render as reference_render
from test_textures import write_image

RHO = 0.5
COLOR = (1.0, 0.5, 0.25)
UP = np.array([0.0, 1.0, 0.0])


def frame(position, emit, x_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """A light-to-world matrix at ``position`` whose -Z is ``emit`` and whose X is nearest ``x_hint``."""
    z = -np.asarray(emit, dtype=np.float64) / np.linalg.norm(emit)
    x = np.asarray(x_hint, dtype=np.float64) - z * np.dot(x_hint, z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, position
    return m


def rgb(img: np.ndarray) -> np.ndarray:
    return img[..., :3].astype(np.float64)


def clip_to_floor(vertices: np.ndarray) -> np.ndarray:
    """The polygon's part above the plane y = 0, the horizon of every floor point."""
    out = []
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        if a[1] >= 0.0:
            out.append(a)
        if (a[1] >= 0.0) != (b[1] >= 0.0):
            out.append(a + (b - a) * (a[1] / (a[1] - b[1])))
    return np.array(out)


def lambert_polygon(points: np.ndarray, vertices: np.ndarray, normal=UP) -> np.ndarray:
    """E / L at ``points`` (..., 3) of a polygon of radiance 1 wholly above their horizon:
    Lambert's formula, 1/2 |sum_edges theta_k n . unit(a_k x a_k+1)|."""
    total = np.zeros(points.shape[:-1])
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        va, vb = a - points, b - points
        va /= np.linalg.norm(va, axis=-1, keepdims=True)
        vb /= np.linalg.norm(vb, axis=-1, keepdims=True)
        cross = np.cross(va, vb)
        theta = np.arccos(np.clip(np.sum(va * vb, axis=-1), -1.0, 1.0))
        total += theta * (cross @ normal) / np.linalg.norm(cross, axis=-1)
    return 0.5 * np.abs(total)


def rect_vertices(m: np.ndarray, width: float, height: float) -> np.ndarray:
    c, x, y = m[:3, 3], m[:3, 0] * width / 2, m[:3, 1] * height / 2
    return np.array([c - x - y, c + x - y, c + x + y, c - x + y])


def sphere_form_factor(points: np.ndarray, centre, radius: float, normal=UP) -> np.ndarray:
    """E / L of a sphere of radiance 1 at ``points``: pi sin^2(a) cos(t) above the horizon, and the
    closed form of the visible part where it crosses it (Snyder 1996); pi inside the sphere."""
    d = np.asarray(centre, dtype=np.float64) - points
    dist = np.linalg.norm(d, axis=-1)
    sin2 = np.minimum((radius / dist) ** 2, 1.0)
    cos_t = (d @ normal) / dist
    sin_t = np.sqrt(np.maximum(1.0 - cos_t ** 2, 1e-300))
    x = np.sqrt(np.maximum(1.0 / sin2 - 1.0, 0.0))
    y = np.clip(-x * cos_t / sin_t, -1.0, 1.0)
    s = sin_t * np.sqrt(1.0 - y * y)
    partial = (cos_t * np.arccos(y) - x * s) * sin2 + np.arctan2(s, x)
    e = np.where(cos_t ** 2 > sin2, math.pi * sin2 * np.maximum(cos_t, 0.0), np.maximum(partial, 0.0))
    return np.where(sin2 >= 1.0, math.pi, e)


def floor_stage(folder, *lights, **material_inputs):
    mat = material(diffuse=(RHO,) * 3, **material_inputs)
    return write_stage(folder, ground(), mat, camera(), *lights)


RECTS = {
    # a 1 m square 0.5 m above the floor, facing it
    "facing": (frame((0.2, 0.5, 0.1), -UP), 1.0, 1.0),
    # tilted 30 degrees down and dipping 0.23 m below the floor: clipped at every floor point's horizon
    "dipping": (frame((0.0, 0.2, -0.5), (0.0, -0.5, math.sqrt(0.75))), 1.0, 1.0),
}


@pytest.mark.parametrize("case", sorted(RECTS))
def test_rect_light_matches_lamberts_polygon_formula(tmp_path, gl_ctx, case):
    m, width, height = RECTS[case]
    stage = floor_stage(tmp_path, light("RectLight", "/Rect", m, intensity=3.0, color=COLOR, width=width,
                                        height=height, shadow_enable=False))
    img, r = render(stage, gl_ctx, size=96)
    points = plane_points(r)
    vertices = rect_vertices(m, width, height)
    front = ((points - m[:3, 3]) @ -m[:3, 2]) > 0.0
    e = np.where(front, lambert_polygon(points, clip_to_floor(vertices)), 0.0)
    expected = RHO / math.pi * e[..., None] * 3.0 * np.array(COLOR)
    assert expected.max() > 0.0 and (case != "dipping" or np.any(vertices[:, 1] < 0.0))
    assert_close(rgb(img), expected)


def test_sphere_form_factor_closed_form_against_quadrature():
    """The closed form the sphere tests use, checked against brute-force quadrature of the cap."""
    rng = np.random.default_rng(1)
    for _ in range(6):
        height, radius = rng.uniform(-0.4, 1.5), 0.5
        centre = np.array([0.0, height, 0.0])
        point = np.array([[rng.uniform(0.6, 2.0), 0.0, 0.0]])
        # directions on a fine grid of the sphere of directions, counted where they hit the light
        u, v = np.meshgrid((np.arange(1500) + 0.5) / 1500, (np.arange(3000) + 0.5) / 3000, indexing="ij")
        cos, phi = 1.0 - 2.0 * u, 2.0 * math.pi * v
        sin = np.sqrt(1.0 - cos * cos)
        dirs = np.stack([sin * np.cos(phi), cos, sin * np.sin(phi)], axis=-1)
        to = centre - point[0]
        b = dirs @ to
        hit = (b > 0.0) & (b * b - (to @ to - radius * radius) >= 0.0) & (cos > 0.0)
        quad = float(np.sum(np.where(hit, cos, 0.0)) * 4.0 * math.pi / cos.size)
        assert abs(sphere_form_factor(point, centre, radius)[0] - quad) <= 2e-3 * math.pi * radius ** 2 / (to @ to) + 1e-4


SPHERES = {"above": ((0.3, 1.2, -0.2), 0.4), "crossing": ((0.3, 0.15, -0.2), 0.5)}


@pytest.mark.parametrize("case", sorted(SPHERES))
def test_sphere_light_matches_the_exact_form_factor(tmp_path, gl_ctx, case):
    centre, radius = SPHERES[case]
    m = np.eye(4)
    m[:3, 3] = centre
    stage = floor_stage(tmp_path, light("SphereLight", "/Sphere", m, intensity=2.0, color=COLOR, radius=radius,
                                        shadow_enable=False))
    img, r = render(stage, gl_ctx, size=96)
    points = plane_points(r)
    expected = RHO / math.pi * sphere_form_factor(points, centre, radius)[..., None] * 2.0 * np.array(COLOR)
    assert_close(rgb(img), expected)


def relative_mean_error(actual: np.ndarray, expected: np.ndarray) -> float:
    """Mean |a - e| over the mean |e|, over the pixels the reference hits."""
    return float(np.mean(np.abs(actual - expected)) / np.mean(np.abs(expected)))


@pytest.mark.parametrize("kind, inputs, m", [
    ("DiskLight", dict(radius=0.4), frame((0.2, 0.6, 0.0), (0.3, -1.0, 0.2))),
    ("CylinderLight", dict(radius=0.1, length=1.5), frame((0.0, 0.4, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.3))),
], ids=["disk", "cylinder"])
def test_disk_and_cylinder_against_the_reference(tmp_path, gl_ctx, kind, inputs, m):
    stage = floor_stage(tmp_path, light(kind, "/Area", m, intensity=2.0, color=COLOR, shadow_enable=False, **inputs))
    img, r = render(stage, gl_ctx, size=64)
    ref = reference_render(load_usd(stage), 1.0, 64, 64)
    error = relative_mean_error(rgb(img), ref.beauty[..., :3].astype(np.float64))
    assert error < 0.01, f"{kind}: mean error {error:.4f} against the reference"


# measured: facing 0.097% mean, 0.36% worst pixel; dipping 0.31% mean, 1.5% worst pixel
SAMPLING_MEAN_BOUND = {"facing": 1e-3, "dipping": 5e-3}
SAMPLING_PIXEL_BOUND = {"facing": 5e-3, "dipping": 2e-2}


@pytest.mark.parametrize("case", sorted(RECTS))
def test_reference_area_sampling_is_within_a_tenth_of_a_percent(tmp_path, case):
    """The reference's 32 x 32 strata against Lambert's formula (horizon-clipped): 0.1% mean (0.5%
    worst pixel); 0.5% mean (2% worst pixel) where the rect dips into the floor, as the points next
    to the cut see it edge-on and only a few of their strata are live. The rect is one-sided: points behind its emitting side get nothing."""
    m, width, height = RECTS[case]
    stage = floor_stage(tmp_path, light("RectLight", "/Rect", m, intensity=3.0, width=width, height=height,
                                        shadow_enable=False))
    scene = load_usd(stage)
    ref = reference_render(scene, 1.0, 48, 48)
    points = ref.hits.position
    front = ((points - m[:3, 3]) @ -m[:3, 2]) > 0.0
    e = np.where(front, lambert_polygon(points, clip_to_floor(rect_vertices(m, width, height))), 0.0)
    got = ref.beauty[..., 0].reshape(-1)[ref.hits.pixels]
    expected = RHO / math.pi * 3.0 * e
    lit = expected > 1e-3 * expected.max()
    vis = ref.visibility["/Rect"].reshape(-1)[ref.hits.pixels]
    assert np.all(np.isnan(vis[~front])) and np.all(got[~front] == 0.0) and (case == "facing" or np.any(~front))
    assert np.mean(np.abs(got - expected)) <= SAMPLING_MEAN_BOUND[case] * np.mean(expected)
    assert np.all(np.abs(got - expected)[lit] <= SAMPLING_PIXEL_BOUND[case] * expected[lit])


def specular_error(actual: np.ndarray, expected: np.ndarray) -> tuple[float, float]:
    """(relative RMSE over the pixels where the reference is above 1% of its peak, the energy ratio
    sum(actual) / sum(expected) over the image): the highlight's shape and its total, apart."""
    where = expected > 0.01 * expected.max()
    rmse = math.sqrt(np.mean((actual[where] - expected[where]) ** 2) / np.mean(expected[where] ** 2))
    return rmse, float(actual.sum() / expected.sum())


# The Gaussian-coverage specular (shaders/include/area_lights.glsl, brdf.glsl's lobe_sigmas), blended
# with the lobe at the centre where the emitter is narrow against the lobe, against the reference's
# integral of the Blinn-Phong lobe over the rect (a black-diffuse floor: the image is the specular
# alone). Measured on llvmpipe: roughness 0.3 (n = 245) relative RMSE 0.031, energy 1.010; roughness
# 0.6 (n = 14) 0.121 and 0.943 (the Gaussian alone: 0.250 and 1.217, its wide lobe overshooting
# where it crosses the floor's horizon). The bounds hold those (docs/radiometry.md, "Area lights").
SPECULAR_BOUNDS = {0.3: (0.04, 0.03), 0.6: (0.15, 0.08)}  # relative RMSE, |energy ratio - 1|


@pytest.mark.parametrize("roughness", sorted(SPECULAR_BOUNDS))
def test_blinn_phong_specular_from_a_rect_light_against_the_reference(tmp_path, gl_ctx, roughness):
    m = frame((0.0, 1.2, -1.0), (0.0, -1.0, 0.6))
    stage = write_stage(tmp_path, ground(), material(diffuse=(0.0,) * 3, specular=(0.5,) * 3, roughness=roughness),
                        camera(), light("RectLight", "/Rect", m, intensity=3.0, width=1.0, height=1.0,
                                        shadow_enable=False))
    img, _ = render(stage, gl_ctx, size=64)
    ref = reference_render(load_usd(stage), 1.0, 64, 64)
    rmse, energy = specular_error(rgb(img)[..., 0], ref.beauty[..., 0].astype(np.float64))
    print(f"roughness {roughness}: specular relative RMSE {rmse:.4f}, energy ratio {energy:.4f}")
    rmse_bound, energy_bound = SPECULAR_BOUNDS[roughness]
    assert rmse < rmse_bound and abs(energy - 1.0) < energy_bound


# The sphere's specular against the reference's integral of the lobe over the sphere, on the same
# black-diffuse floor. Measured on llvmpipe, relative RMSE and energy ratio, (radius m, roughness):
# (0.05, 0.8) 0.0005 and 1.000, (0.05, 0.3) 0.014 and 0.999, (0.3, 0.8) 0.009 and 1.004, (0.3, 0.3)
# 0.036 and 0.987. The Gaussian alone gave 0.37 and 0.72 under both rough lobes: a narrow cap took
# the Gaussian's slope for the lobe's.
SPHERE_SPECULAR_BOUNDS = {(0.05, 0.8): (0.01, 0.01), (0.05, 0.3): (0.03, 0.01),
                          (0.3, 0.8): (0.02, 0.01), (0.3, 0.3): (0.05, 0.02)}  # relative RMSE, |energy - 1|


@pytest.mark.parametrize("radius, roughness", sorted(SPHERE_SPECULAR_BOUNDS))
def test_blinn_phong_specular_from_a_sphere_light_against_the_reference(tmp_path, gl_ctx, radius, roughness):
    stage = write_stage(tmp_path, ground(), material(diffuse=(0.0,) * 3, specular=(0.5,) * 3, roughness=roughness),
                        camera(), light("SphereLight", "/Ball", translate((0.0, 1.2, -1.0)), intensity=3.0,
                                        radius=radius, normalize=True, shadow_enable=False))
    img, _ = render(stage, gl_ctx, size=64)
    ref = reference_render(load_usd(stage), 1.0, 64, 64)
    rmse, energy = specular_error(rgb(img)[..., 0], ref.beauty[..., 0].astype(np.float64))
    print(f"radius {radius}, roughness {roughness}: specular relative RMSE {rmse:.4f}, energy ratio {energy:.4f}")
    rmse_bound, energy_bound = SPHERE_SPECULAR_BOUNDS[radius, roughness]
    assert rmse < rmse_bound and abs(energy - 1.0) < energy_bound


@pytest.mark.parametrize("normalize", [True, False])
def test_normalize_keeps_power_or_scales_it_by_area(tmp_path, gl_ctx, normalize):
    """Far from the light (here 3 m above the floor, 0.5 and 1 m squares) the irradiance is the
    power's: the same for both sizes when normalized, 4 times for the larger one when not."""
    def image(size: float):
        folder = tmp_path / f"{size}"
        folder.mkdir()
        stage = floor_stage(folder, light("RectLight", "/Rect", frame((0.0, 3.0, 0.0), -UP), intensity=2.0,
                                          width=size, height=size, normalize=normalize, shadow_enable=False))
        img, r = render(stage, gl_ctx, size=48)
        points = plane_points(r)
        vertices = rect_vertices(frame((0.0, 3.0, 0.0), -UP), size, size)
        radiance = 2.0 / (size * size) if normalize else 2.0
        assert_close(rgb(img), RHO / math.pi * radiance * lambert_polygon(points, vertices)[..., None]
                     * np.ones(3))
        return rgb(img)
    small, large = image(0.5), image(1.0)
    ratio = float(np.mean(large) / np.mean(small))
    assert ratio == pytest.approx(1.0 if normalize else 4.0, rel=0.02)


# -- a RectLight's inputs:texture:file (renderer/lighting/emission_texture.py) ------------------

def textured_rect(folder, image: np.ndarray, name: str = "glow.exr") -> str:
    write_image(folder / name, image, oiio.FLOAT)
    m, width, height = RECTS["facing"]
    return light("RectLight", "/Rect", m, f"asset inputs:texture:file = @{name}@", intensity=3.0, width=width,
                 height=height, shadow_enable=False)


def test_a_uniform_texture_is_the_rect_of_its_colour(tmp_path, gl_ctx):
    """A constant image multiplies the radiance exactly, in the renderer and the reference."""
    tint = (0.8, 0.4, 0.2)
    textured = floor_stage(tmp_path, textured_rect(tmp_path, np.tile(np.array(tint), (8, 16, 1))))
    m, width, height = RECTS["facing"]
    plain = write_stage(tmp_path, ground(), material(diffuse=(RHO,) * 3), camera(),
                        light("RectLight", "/Rect", m, intensity=3.0, color=tint, width=width, height=height,
                              shadow_enable=False), name="plain.usda")
    img, _ = render(textured, gl_ctx, size=64)
    ref_img, _ = render(plain, gl_ctx, size=64)
    assert rgb(ref_img).max() > 0.0
    assert np.allclose(rgb(img), rgb(ref_img), rtol=1e-5, atol=1e-7 * rgb(ref_img).max())
    textured_ref = reference_render(load_usd(textured), 1.0, 32, 32).beauty[..., :3]
    plain_ref = reference_render(load_usd(plain), 1.0, 32, 32).beauty[..., :3]
    assert np.allclose(textured_ref, plain_ref, rtol=1e-9, atol=1e-12)


def test_a_two_tone_texture_keeps_its_power_and_the_reference_places_it(tmp_path, gl_ctx):
    """Left half of the image bright, right half dark: UsdLux puts the image's s = 0 at the rect's
    +X edge, so the reference's floor is brighter towards +X; the main pass lights with the mean,
    so its total matches the reference's within 1% while the per-pixel error is what the mean
    leaves out (measured: 34% relative mean error on the floor here, the price of the mean)."""
    image = np.zeros((8, 16, 3))
    image[:, :8] = 1.0
    image[:, 8:] = 0.1
    stage_path = floor_stage(tmp_path, textured_rect(tmp_path, image))
    scene = load_usd(stage_path)
    img, r = render(stage_path, gl_ctx, size=48)
    ref = reference_render(scene, 1.0, 48, 48).beauty[..., :3].astype(np.float64)
    ours = rgb(img)
    assert math.isclose(float(ours.sum()), float(ref.sum()), rel_tol=0.01)
    x = plane_points(r)[..., 0] - RECTS["facing"][0][0, 3]
    plus, minus = (x > 0.3) & (x < 1.0), (x < -0.3) & (x > -1.0)
    assert ref[plus].mean() > 2.0 * ref[minus].mean()
    assert math.isclose(ours[plus].mean(), ours[minus].mean(), rel_tol=0.35)  # the mean: nearly symmetric
    error = relative_mean_error(ours, ref)
    assert 0.2 < error < 0.45, error  # measured 0.336


def test_a_missing_texture_warns_and_the_rect_emits_its_colour(tmp_path, capsys):
    m, width, height = RECTS["facing"]
    missing = light("RectLight", "/Rect", m, "asset inputs:texture:file = @nowhere.png@", intensity=3.0,
                    width=width, height=height)
    path = floor_stage(tmp_path, missing)
    scene = load_usd(path)
    assert scene.lights[0].texture == ""
    assert any(w.startswith("/Rect: inputs:texture:file nowhere.png not found") for w in scene.warnings)
    with pytest.raises(SceneError, match="inputs:texture:file not found"):
        load_usd(path, strict=True)
