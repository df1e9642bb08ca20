"""Lighting against closed forms (docs/radiometry.md), rendered for real on EGL from USD stages.

The scene is a 100 m Lambertian ground (specular workflow, specularColor 0, so k_s = 0) seen
obliquely from (0, 4, 6); each pixel's expected value is computed from the world point where the
pixel-centre ray meets the plane, so distance and angle vary over the image. Tolerances: 1% per
pixel against closed forms, 1e-4 relative for additivity, 1e-5 where only a power of two differs.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import (assert_close, attr, camera, ground, light, material, plane_points, point_irradiance, prim, render,
                      translate, write_stage)
from renderer.scene import SPHERE, Light, Track
from renderer.scene.camera import look_at, projection_matrix, view_matrix
from renderer.scene.frame import camera_state

RHO = 0.5
LAMBERT = RHO / math.pi
COLOR = (1.0, 0.5, 0.25)
POS = np.array([0.5, 2.0, 0.3])


def lambert_stage(folder, *lights, **kw):
    return write_stage(folder, ground(), material(diffuse=(RHO,) * 3), camera(), *lights, **kw)


def rgb(img: np.ndarray) -> np.ndarray:
    return img[..., :3].astype(np.float64)


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def cos_to_axis(points: np.ndarray, position, axis) -> np.ndarray:
    """cos of the angle between the light's emission axis and the direction to each point."""
    d = points - np.asarray(position, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return (d @ axis) / np.linalg.norm(d, axis=-1)


def shaping(cos_theta: np.ndarray, angle: float, softness: float = 0.0, focus: float = 0.0) -> np.ndarray:
    """cone(theta) * focus(theta) of docs/radiometry.md."""
    cos_outer = math.cos(math.radians(angle))
    cos_inner = math.cos(math.radians(angle) * (1.0 - softness))
    cone = smoothstep(cos_outer, cos_inner, cos_theta) if softness > 0 else (cos_theta >= cos_outer) * 1.0
    return cone * np.maximum(cos_theta, 0.0) ** focus


@pytest.mark.parametrize("normalize, scale, treat_as_point, J_of_L", [
    (True, 1.0, False, lambda L, r: L / 4.0),
    (False, 1.0, False, lambda L, r: L * math.pi * r * r),
    (False, 2.0, False, lambda L, r: L * math.pi * (2 * r) ** 2),  # radius times the world scale
    (True, 2.0, False, lambda L, r: L / 4.0),  # normalized: the size does not matter
    (False, 1.0, True, lambda L, r: L * math.pi * r * r),  # treatAsPoint keeps the radius for J
], ids=["normalized", "unnormalized", "unnormalized-scaled", "normalized-scaled", "treatAsPoint"])
def test_sphere_light_over_lambertian_plane(tmp_path, gl_ctx, normalize, scale, treat_as_point, J_of_L):
    m = translate(POS) @ np.diag([scale, scale, scale, 1.0])
    extra = ["bool treatAsPoint = 1"] if treat_as_point else []
    stage = lambert_stage(tmp_path, light("SphereLight", "/L", m, *extra, intensity=10.0, radius=0.1,
                                          color=COLOR, normalize=normalize))
    img, r = render(stage, gl_ctx)
    J = J_of_L(10.0 * np.array(COLOR), 0.1)
    assert_close(rgb(img), LAMBERT * point_irradiance(plane_points(r), POS, J))
    assert np.all(img[..., 3] == 1.0)


@pytest.mark.parametrize("angle, normalize, E_of_L", [
    (0.0, False, lambda L: L),  # angle 0: the intensity is the irradiance
    (0.0, True, lambda L: L),
    (10.0, False, lambda L: L * math.pi * math.sin(math.radians(5.0)) ** 2),
    (10.0, True, lambda L: L),
], ids=["angle0", "angle0-normalized", "angle10", "angle10-normalized"])
def test_distant_light(tmp_path, gl_ctx, angle, normalize, E_of_L):
    towards = np.array([1.0, 3.0, 2.0]) / math.sqrt(14.0)
    stage = lambert_stage(tmp_path, light("DistantLight", "/Sun", look_at(towards * 10, (0, 0, 0)), intensity=3.0,
                                          color=COLOR, angle=angle, normalize=normalize))
    img, _ = render(stage, gl_ctx)
    expected = LAMBERT * E_of_L(3.0 * np.array(COLOR)) * towards[1]
    assert_close(rgb(img), np.broadcast_to(expected, img[..., :3].shape))


SPOT_POS = np.array([0.0, 3.0, 0.0])
SPOT_AIM = np.array([0.3, 0.0, -0.5])


@pytest.mark.parametrize("angle, softness, focus", [(25.0, 0.0, 0.0), (25.0, 0.4, 0.0), (40.0, 0.3, 4.0)],
                         ids=["hard-edge", "soft-edge", "soft-edge-focus"])
def test_spot_light_cone(tmp_path, gl_ctx, angle, softness, focus):
    stage = lambert_stage(tmp_path, light("SphereLight", "/Spot", look_at(SPOT_POS, SPOT_AIM), intensity=40.0,
                                          radius=0.05, normalize=True, shaping_cone_angle=angle,
                                          shaping_cone_softness=softness, shaping_focus=focus))
    img, r = render(stage, gl_ctx)
    points = plane_points(r)
    cos_theta = cos_to_axis(points, SPOT_POS, SPOT_AIM - SPOT_POS)
    theta = np.degrees(np.arccos(np.clip(cos_theta, -1, 1)))
    expected = LAMBERT * point_irradiance(points, SPOT_POS, [10.0] * 3) * shaping(cos_theta, angle, softness,
                                                                                 focus)[..., None]
    # A hard edge is a step: leave out pixels within 0.05 degrees of it (float32 vs float64 angles).
    keep = np.abs(theta - angle) > 0.05 if softness == 0 else np.ones_like(theta, dtype=bool)
    assert_close(rgb(img)[keep], expected[keep])
    inside, outside = theta < angle * (1 - softness), theta > angle
    assert inside.sum() > 50 and outside.sum() > 100
    assert np.all(rgb(img)[outside] == 0.0), "light outside the cone"
    if softness > 0:
        band = ~inside & ~outside
        assert band.sum() > 50, "the soft edge covers too few pixels to test"
        ratio = rgb(img)[band][:, 0] / (LAMBERT * point_irradiance(points, SPOT_POS, [10.0] * 3)[band][:, 0]
                                        * np.maximum(cos_theta[band], 0) ** focus)
        assert ratio.min() < 0.2 and ratio.max() > 0.8, "the soft edge does not fall off from 1 to 0"


def test_exposure_doubles_per_stop(tmp_path, gl_ctx):
    images = {}
    for stops in (-1.0, 0.0, 1.0, 3.0):
        folder = tmp_path / f"e{stops:g}"
        folder.mkdir()
        stage = lambert_stage(folder, light("SphereLight", "/L", translate(POS), intensity=10.0, exposure=stops,
                                            normalize=True))
        images[stops] = rgb(render(stage, gl_ctx)[0])
    for stops in (-1.0, 1.0, 3.0):
        assert_close(images[stops], images[0.0] * 2.0 ** stops, rtol=1e-5, what=f"exposure {stops:g}")


def test_color_temperature_6500_is_white(tmp_path, gl_ctx):
    def image(*temperature):
        folder = tmp_path / "_".join(map(str, temperature or ("off",)))
        folder.mkdir()
        kw = dict(enableColorTemperature=True, colorTemperature=temperature[0]) if temperature else {}
        return rgb(render(lambert_stage(folder, light("SphereLight", "/L", translate(POS), intensity=10.0,
                                                      normalize=True, **kw)), gl_ctx)[0])

    off, white, warm = image(), image(6500.0), image(3000.0)
    assert_close(white, off, rtol=1e-5, what="6500 K")
    assert_close(white[..., 1], white[..., 0], rtol=1e-5, what="6500 K green vs red")
    assert_close(white[..., 2], white[..., 0], rtol=1e-5, what="6500 K blue vs red")
    # 3000 K is warmer at the same luminance (the tint is scaled to luminance 1).
    assert np.all(warm[..., 0] > warm[..., 1]) and np.all(warm[..., 1] > warm[..., 2])
    luma = warm @ np.array([0.2126, 0.7152, 0.0722])
    assert_close(luma, off[..., 0], rtol=1e-4, what="3000 K luminance")


HIGHLIGHT_LIGHT = np.array([-1.0, 2.0, -2.0])
EYE = np.array([0.0, 4.0, 6.0])


@pytest.mark.parametrize("model", ["phong", "blinn-phong"])
def test_highlight_at_the_mirror_point(tmp_path, gl_ctx, model):
    roughness = 0.2  # alpha = 0.04, n = 2 / alpha^2 - 2 = 1248
    n = 2.0 / (roughness ** 2) ** 2 - 2.0
    stage = write_stage(tmp_path, ground(), material(diffuse=(0, 0, 0), specular=(1, 1, 1), roughness=roughness),
                        camera(eye=EYE), light("SphereLight", "/L", translate(HIGHLIGHT_LIGHT), "bool treatAsPoint = 1",
                                               intensity=4.0, normalize=True), layer_data={"luces:specularModel": model})
    img, r = render(stage, gl_ctx, size=96)
    points = plane_points(r)
    to_light = HIGHLIGHT_LIGHT - points
    d2 = np.sum(to_light ** 2, axis=-1)
    ld = to_light / np.sqrt(d2)[..., None]
    view = EYE - points
    view /= np.linalg.norm(view, axis=-1, keepdims=True)
    normal = np.array([0.0, 1.0, 0.0])
    if model == "phong":
        reflected = -ld + 2.0 * (ld @ normal)[..., None] * normal
        c = np.sum(reflected * view, axis=-1)
    else:
        half = ld + view
        c = (half @ normal) / np.linalg.norm(half, axis=-1)
    expected = (1.0 / d2) * np.maximum(c, 0.0) ** n  # k_s = 1, J = 4 / 4
    lit = expected > 1e-3 * expected.max()
    assert lit.sum() > 20
    assert_close(rgb(img)[..., 0][lit], expected[lit], what=f"{model} lobe")

    # The mirror point: where the eye's ray to the light's mirror image (y -> -y) crosses the plane.
    mirror_light = HIGHLIGHT_LIGHT * np.array([1.0, -1.0, 1.0])
    s = EYE[1] / (EYE[1] - mirror_light[1])
    mirror = EYE + s * (mirror_light - EYE)
    cam = camera_state(r.camera, 1.0)
    clip = projection_matrix(cam, 1.0) @ view_matrix(cam) @ np.append(mirror, 1.0)
    ndc = clip[:2] / clip[3]
    col, row = (ndc[0] + 1) / 2 * 96 - 0.5, (1 - ndc[1]) / 2 * 96 - 0.5
    peak_row, peak_col = np.unravel_index(np.argmax(img[..., 0]), img.shape[:2])
    assert abs(peak_row - row) <= 1.0 and abs(peak_col - col) <= 1.0, \
        f"{model} peak at pixel ({peak_row}, {peak_col}), mirror point at ({row:.2f}, {col:.2f})"


def _lights(kind: str, path: str) -> str:
    return {
        "sphere": light("SphereLight", path, translate((1.0, 1.5, -1.0)), intensity=20.0, radius=0.2, color=COLOR),
        "spot": light("SphereLight", path, look_at((-1.0, 2.5, 0.5), (0.0, 0.0, 0.0)), intensity=30.0,
                      normalize=True, shaping_cone_angle=30.0, shaping_cone_softness=0.5),
        "distant": light("DistantLight", path, look_at((2.0, 3.0, 1.0), (0.0, 0.0, 0.0)), intensity=0.7,
                         angle=0.0, color=(0.3, 0.6, 1.0)),
        "rect": light("RectLight", path, look_at((0.0, 2.0, 2.0), (0.0, 0.0, 0.0)), intensity=5.0, width=0.5,
                      height=0.8),
        "disk": light("DiskLight", path, look_at((2.0, 1.0, 0.0), (0.0, 0.0, 0.0)), intensity=6.0, radius=0.3,
                      color=COLOR),
        "dome": light("DomeLight", path, intensity=0.2, color=(0.2, 0.4, 1.0)),
    }[kind]


@pytest.mark.parametrize("a, b", [("sphere", "distant"), ("spot", "rect"), ("disk", "dome")])
def test_lights_add(tmp_path, gl_ctx, a, b):
    """Rendering A and B together equals the sum of each alone (default metallic material, so the
    Blinn-Phong lobe with k_s = 0.04 is in the sum too)."""
    def image(*kinds):
        folder = tmp_path / "_".join(kinds)
        folder.mkdir()
        stage = write_stage(folder, ground(), material(diffuse=(0.6, 0.4, 0.2), roughness=0.4,
                                                       specular_workflow=False), camera(),
                            *(_lights(k, f"/{k}") for k in kinds))
        return rgb(render(stage, gl_ctx)[0])

    both, alone_a, alone_b = image(a, b), image(a), image(b)
    assert alone_a.max() > 0 and alone_b.max() > 0
    assert_close(both, alone_a + alone_b, rtol=1e-4, what=f"{a}+{b}")


def test_64_lights_in_one_frame(tmp_path, gl_ctx):
    rng = np.random.default_rng(7)
    prims, lights, expected_E = [], [], 0.0
    for i in range(64):
        pos = rng.uniform([-4.0, 0.5, -4.0], [4.0, 3.0, 4.0])
        color = tuple(rng.uniform(0.2, 1.0, 3))
        intensity, radius, normalize = float(rng.uniform(1, 20)), float(rng.uniform(0.02, 0.2)), bool(i % 2)
        L = intensity * np.array(color)
        J = L / 4.0 if normalize else L * math.pi * radius ** 2
        kw = {}
        if i % 3 == 0:  # every third one a spot aimed at the ground
            aim = np.array([pos[0] + rng.uniform(-1, 1), 0.0, pos[2] + rng.uniform(-1, 1)])
            transform = look_at(pos, aim)
            kw = dict(shaping_cone_angle=float(rng.uniform(20, 60)), shaping_cone_softness=float(rng.uniform(0.1, 1)))
            lights.append((pos, J, aim - pos, kw))
        else:
            transform = translate(pos)
            lights.append((pos, J, None, kw))
        # Shadows off: 64 shadowed point lights need 384 atlas tiles (the atlas holds 256), and
        # this test is about the light block; shadows have their own tests.
        prims.append(light("SphereLight", f"/L{i:02d}", transform, intensity=intensity, radius=radius,
                           normalize=normalize, color=color, shadow_enable=False, **kw))
    img, r = render(lambert_stage(tmp_path, *prims), gl_ctx)
    points = plane_points(r)
    for pos, J, axis, kw in lights:
        cone = 1.0 if axis is None else shaping(cos_to_axis(points, pos, axis), kw["shaping_cone_angle"],
                                                kw["shaping_cone_softness"])[..., None]
        expected_E = expected_E + point_irradiance(points, pos, J) * cone
    assert len(r.registry.lights) == 64 and r.registry.compiles == r.counters.programs_compiled
    assert_close(rgb(img), LAMBERT * expected_E, what="64 lights")


def _script_light(position, intensity: float):
    """A light made without USD, as a script drives the registry."""
    return Light("/script", SPHERE, Track.constant(translate(position)), intensity=Track.constant(intensity),
                 normalize=True)


def test_registry_script_light_create_update_disable_enable_delete(tmp_path, gl_ctx):
    stage = lambert_stage(tmp_path, light("SphereLight", "/L", translate(POS), intensity=10.0, normalize=True))
    img, r = render(stage, gl_ctx)
    points = plane_points(r)
    scene_only = LAMBERT * point_irradiance(points, POS, [2.5] * 3)
    other = np.array([-2.0, 1.0, 1.0])
    compiles = r.registry.compiles  # after the first frame: nothing may compile from here on

    light_id = r.registry.create_light(_script_light(other, 8.0))
    assert_close(rgb(r.frame(1.0)), scene_only + LAMBERT * point_irradiance(points, other, [2.0] * 3), what="created")
    r.registry.update_light(light_id, _script_light(other, 16.0))
    assert_close(rgb(r.frame(1.0)), scene_only + LAMBERT * point_irradiance(points, other, [4.0] * 3), what="updated")
    r.registry.disable_light(light_id)
    assert_close(rgb(r.frame(1.0)), scene_only, what="disabled")
    r.registry.enable_light(light_id)
    assert_close(rgb(r.frame(1.0)), scene_only + LAMBERT * point_irradiance(points, other, [4.0] * 3), what="enabled")
    r.registry.delete_light(light_id)
    assert_close(rgb(r.frame(1.0)), scene_only, what="deleted")
    assert r.registry.compiles == compiles


def test_a_renderer_compiles_another_shader_folder(tmp_path, gl_ctx):
    """Renderer(shader_folder=...) compiles that folder's files (shader development, and
    benchmarks/shader_costs.py): a copy of shaders/ whose surface doubles its output doubles the image."""
    import shutil

    from renderer.io.usd import load_usd
    from renderer.frame_loop import Renderer, RenderSettings
    from renderer.resources import shaders_dir
    folder = tmp_path / "shaders"
    shutil.copytree(shaders_dir(), folder)
    surface = folder / "surface.frag"
    line = "    out_color = vec4(color * u_exposure_scale, 1.0);"
    assert surface.read_text().count(line) == 1  # the line this test edits
    surface.write_text(surface.read_text().replace(line, line.replace("vec4(color", "vec4(2.0 * color")))
    stage = lambert_stage(tmp_path, light("SphereLight", "/L", translate(POS), intensity=10.0, normalize=True))
    img = Renderer(load_usd(stage), RenderSettings(width=32, height=32), gl_ctx, shader_folder=folder).frame(1.0)
    shipped, _ = render(stage, gl_ctx, size=32)
    assert shipped[..., :3].max() > 0.0
    assert np.allclose(img[..., :3], 2.0 * shipped[..., :3], rtol=1e-6, atol=0.0)


def test_registry_scene_light_disable_enable_delete(tmp_path, gl_ctx):
    stage = lambert_stage(tmp_path, light("SphereLight", "/A", translate(POS), intensity=10.0, normalize=True),
                          light("SphereLight", "/B", translate((-2.0, 1.0, 1.0)), intensity=8.0, normalize=True))
    img, r = render(stage, gl_ctx)
    points = plane_points(r)
    only_a = LAMBERT * point_irradiance(points, POS, [2.5] * 3)
    only_b = LAMBERT * point_irradiance(points, (-2.0, 1.0, 1.0), [2.0] * 3)
    assert_close(rgb(img), only_a + only_b, what="both")
    id_a, id_b = r.scene_light_ids
    compiles = r.registry.compiles
    r.registry.disable_light(id_b)
    assert_close(rgb(r.frame(1.0)), only_a, what="scene light B disabled")
    r.registry.enable_light(id_b)
    assert_close(rgb(r.frame(1.0)), only_a + only_b, what="scene light B enabled")
    r.registry.delete_light(id_a)
    assert_close(rgb(r.frame(1.0)), only_b, what="scene light A deleted")
    assert r.registry.compiles == compiles


def test_dome_and_ambient_light_a_lambertian_surface(tmp_path, gl_ctx):
    """A constant dome of radiance L gives rho * L; the scene's ambient term adds k_d * ambient."""
    stage = lambert_stage(tmp_path, light("DomeLight", "/Dome", intensity=0.5, color=COLOR),
                          layer_data={"luces:ambient": (0.1, 0.2, 0.3)})
    img, _ = render(stage, gl_ctx)
    expected = RHO * (0.5 * np.array(COLOR) + np.array([0.1, 0.2, 0.3]))
    assert_close(rgb(img), np.broadcast_to(expected, img[..., :3].shape), rtol=1e-5)


def test_light_diffuse_and_specular_inputs_scale_their_lobes(tmp_path, gl_ctx):
    def image(name, mat, **kw):
        folder = tmp_path / name
        folder.mkdir()
        stage = write_stage(folder, ground(), mat, camera(eye=EYE),
                            light("SphereLight", "/L", translate(HIGHLIGHT_LIGHT), intensity=4.0, normalize=True, **kw))
        return rgb(render(stage, gl_ctx)[0])

    diffuse_mat = material(diffuse=(RHO,) * 3)
    specular_mat = material(diffuse=(0, 0, 0), specular=(1, 1, 1), roughness=0.3)
    assert_close(image("d", diffuse_mat, diffuse=0.25), 0.25 * image("d1", diffuse_mat), rtol=1e-5, what="diffuse")
    assert_close(image("s", specular_mat, specular=0.5), 0.5 * image("s1", specular_mat), rtol=1e-5, what="specular")
    assert np.all(image("s0", specular_mat, specular=0.0) == 0.0)


@pytest.mark.parametrize("meters_per_unit", [1e-3, 1e4])
def test_smooth_normals_stay_smooth_at_any_scene_scale(tmp_path, gl_ctx, meters_per_unit):
    """A sphere under a distant light looks the same in metres, millimetres and 10 km units: the
    normal matrix is scaled to stretch by at most 1, so the shader's test for normals that cancel
    (and its facet fallback) does not trip on a large scale."""
    sun = light("DistantLight", "/Sun", look_at((1.0, 2.0, 1.5), (0.0, 0.0, 0.0)), intensity=3.0, normalize=True,
                shadow_enable=False)
    prims = [prim("Sphere", "/Ball", attr("double", "radius", 1.0)), camera(eye=(0.0, 1.0, 4.0)), sun]
    images = []
    for mpu in (1.0, meters_per_unit):
        folder = tmp_path / f"mpu{mpu:g}"
        folder.mkdir()
        images.append(render(write_stage(folder, *prims, meters_per_unit=mpu), gl_ctx, size=96)[0])
    lit = images[0][..., 0] > 1e-3
    assert lit.sum() > 1000
    np.testing.assert_allclose(images[1][lit], images[0][lit], rtol=1e-4)
