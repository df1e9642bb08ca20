"""SH environment lighting end to end: USD DomeLight -> renderer.load -> real GL render -> closed forms.

The test object is a unit sphere (UsdGeom Sphere, tessellated 64 x 32) of albedo 1 (specular
workflow, specularColor 0, so k_s = 0) seen from (0, 0, 4). Each pixel's expected value comes from
the sphere normal where the pixel-centre ray meets the *analytic* sphere; pixels whose normal is
more than 57 degrees from the view direction are left out, because there the flat facets' normals
drift from the analytic ones by more than the tolerance (the facets, not the SH, set that limit).
Tolerances: 0.5% for the white furnace, 1% against the closed-form irradiance, 1e-4 relative where
two renders must agree. Projections are cached in a per-test folder (LUCES_CACHE_DIR).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import assert_close, attr, camera, ground, light, material, mesh, pixel_rays, prim, write_stage
from renderer import load
from renderer.lighting import envmap, sh
from renderer.cli import main
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene import DISTANT
from renderer.scene.frame import frame_state

ENV = Path(__file__).resolve().parents[1] / "scenes" / "env"
SIZE = 96
GRACE = sh.PRESETS["grace_cathedral"]
FACING = 0.3  # kept pixels: cos^2 of the angle between normal and view ray above 0.3 (57 degrees)


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch) -> Path:
    """Every test projects into its own cache, so hits and misses are this test's own."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("LUCES_CACHE_DIR", str(folder))
    return folder


# -- stages --------------------------------------------------------------------------------------

def dome(*lines: str, path: str = "/Dome", **inputs) -> str:
    return light("DomeLight", path, None, *lines, **inputs)


def texture(file: Path | str) -> str:
    return f"asset inputs:texture:file = @{file}@"


def coefficients(values: np.ndarray) -> str:
    return attr("float3[]", "luces:sh:coefficients", [tuple(map(float, c)) for c in np.asarray(values)])


PRESET = 'string luces:sh:preset = "grace_cathedral"'


def ball(path: str = "/Ball", radius: float = 1.0) -> str:
    return prim("Sphere", path, f"double radius = {radius!r}", "rel material:binding = </Mat>",
                meta='    prepend apiSchemas = ["MaterialBindingAPI"]')


def sphere_stage(folder: Path, *lights: str, up: str = "Y", eye=(0.0, 0.0, 4.0), extra=()) -> Path:
    """The albedo-1 unit sphere at the origin, the camera at ``eye``, and ``lights``."""
    folder.mkdir(parents=True, exist_ok=True)
    return write_stage(folder, ball(), material(diffuse=(1.0, 1.0, 1.0)), camera(eye=eye), *extra, *lights, up=up)


def write_exr(path: Path, pixels: np.ndarray) -> Path:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], oiio.FLOAT)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels, np.float32)), oiio.geterror()
    out.close()
    return path


def render(stage: Path, ctx, size: int = SIZE, **settings) -> tuple[np.ndarray, Renderer]:
    """Load through ``renderer.load`` (SH prepared as the CLI does) and render frame 1: (RGB, renderer)."""
    r = Renderer(load(stage), RenderSettings(width=size, height=size, **settings), ctx=ctx)
    return r.frame(1.0)[..., :3].astype(np.float64), r


def sphere_normals(r: Renderer, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Analytic unit normal of the centred sphere at each pixel, and the mask of pixels facing the
    camera by more than FACING (NaN-free: the normal of a miss is meaningless but finite)."""
    origin, direction = pixel_rays(r)
    b = np.sum(origin * direction, axis=-1)
    disc = b * b - (np.sum(origin * origin, axis=-1) - radius * radius)
    s = -b - np.sqrt(np.maximum(disc, 0.0))
    normals = (origin + s[..., None] * direction) / radius
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True), disc > FACING * radius * radius


def rotation_y(degrees: float) -> np.ndarray:
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_x(degrees: float) -> np.ndarray:
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def relative_rmse(estimate: np.ndarray, reference: np.ndarray) -> float:
    return float(np.sqrt(np.mean((estimate - reference) ** 2)) / np.sqrt(np.mean(reference ** 2)))


# -- white furnace -------------------------------------------------------------------------------

L_FURNACE = np.array([0.8, 0.6, 0.4])


def furnace_texture(folder: Path) -> str:
    return texture(write_exr(folder / "constant.exr", np.broadcast_to(L_FURNACE, (16, 32, 3))))


FURNACES = {
    "exr-texture": (furnace_texture, {}),
    "constant-coefficients": (lambda folder: coefficients(np.vstack([L_FURNACE * math.sqrt(4 * math.pi),
                                                                      np.zeros((8, 3))])), {}),
    "per-vertex": (lambda folder: furnace_texture(folder) + "\nbool luces:sh:perVertex = 1", {}),
    "per-vertex-setting": (furnace_texture, {"sh_per_vertex": True}),
}


@pytest.mark.parametrize("case", list(FURNACES))
def test_white_furnace_renders_the_environment_radiance(tmp_path, gl_ctx, case):
    """Constant L all round, albedo 1, no direct light: E = pi L for every normal, radiance L. The
    sphere and a ground plane under it cover all normal directions the camera sees."""
    make_lines, settings = FURNACES[case]
    stage = write_stage(tmp_path, ball(), ground(size=20.0, height=-1.0), material(diffuse=(1.0, 1.0, 1.0)),
                        camera(eye=(0.0, 2.5, 4.0)), dome(make_lines(tmp_path)))
    img, r = render(stage, gl_ctx, size=64, **settings)
    assert "SH_LIGHTING" in r.plan.defines
    assert ("SH_PER_VERTEX" in r.plan.defines) == case.startswith("per-vertex")
    covered = r.read_back()[..., 3] == 1.0
    assert covered.mean() > 0.75
    assert_close(img[covered], np.broadcast_to(L_FURNACE, img[covered].shape), rtol=0.005, what=case)


# -- closed form: the Grace Cathedral preset -----------------------------------------------------

@pytest.mark.parametrize("eye", [(0.0, 0.0, 4.0), (0.0, 0.0, -4.0), (4.0, 1.0, 0.0)], ids=["front", "back", "side"])
def test_sphere_under_grace_cathedral_matches_ramamoorthi_hanrahan(tmp_path, gl_ctx, eye):
    """Radiance = irradiance_quadratic(preset, n) * albedo / pi at each kept pixel, within 1%;
    three views cover most of the sphere's normals."""
    img, r = render(sphere_stage(tmp_path, dome(PRESET), eye=eye), gl_ctx)
    normals, kept = sphere_normals(r)
    assert kept.sum() > 1000
    expected = sh.irradiance_quadratic(GRACE, normals) / math.pi
    assert_close(img[kept], expected[kept], rtol=0.01, what="Grace Cathedral sphere")


def test_per_vertex_sh_is_close_to_per_pixel(tmp_path, gl_ctx):
    """Gouraud SH interpolates irradiance over the 64 x 32 facets: the quadratic irradiance differs
    from its interpolation by second-order terms, an absolute error: within 1% of the brightest
    pixel here (2% relative at the darkest). The variant is really switched."""
    stage = sphere_stage(tmp_path, dome(PRESET, "bool luces:sh:perVertex = 1"))
    per_vertex, r = render(stage, gl_ctx)
    per_pixel, r_pixel = render(stage, gl_ctx, sh_per_vertex=False)
    assert "SH_PER_VERTEX" in r.plan.defines and "SH_PER_VERTEX" not in r_pixel.plan.defines
    normals, kept = sphere_normals(r)
    expected = (sh.irradiance_quadratic(GRACE, normals) / math.pi)[kept]
    error = np.abs(per_vertex[kept] - expected).max() / expected.max()
    print(f"\nper-vertex SH, Grace Cathedral sphere: max error {error:.3%} of the peak")
    assert error < 0.01
    assert not np.array_equal(per_vertex, per_pixel)


@pytest.mark.parametrize("order", [0, 1, 2, 4])
def test_sh_order_of_a_texture_is_rendered_as_projected(tmp_path, gl_ctx, order):
    """luces:sh:order picks the bands: the render equals sh.irradiance of the projection to that
    order (the shader's recurrence against numpy's basis, 1%); order 0 is flat."""
    img, r = render(sphere_stage(tmp_path, dome(texture(ENV / "studio.exr"), f"int luces:sh:order = {order}")), gl_ctx)
    assert r.plan.defines["SH_ORDER"] == order
    normals, kept = sphere_normals(r)
    expected = sh.irradiance(sh.project(envmap.read_latlong(ENV / "studio.exr"), order), normals) / math.pi
    assert_close(img[kept], expected[kept], rtol=0.01, what=f"order {order}")


def test_per_vertex_sh_on_the_back_of_a_double_sided_surface(tmp_path, gl_ctx):
    """A double-sided quad whose normal points down, seen from above: both variants must light it
    with the irradiance of +Y (the normal flipped towards the viewer), as direct lights do."""
    s = 5.0
    facing_down = mesh("/Quad", [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)], [4], [0, 1, 2, 3],
                       "uniform bool doubleSided = 1")
    stage = write_stage(tmp_path, facing_down, material(diffuse=(1.0, 1.0, 1.0)), camera(eye=(0.0, 4.0, 3.0)),
                        dome(PRESET))
    up = sh.irradiance_quadratic(GRACE, np.array([0.0, 1.0, 0.0])) / math.pi
    for per_vertex in (False, True):
        img, _ = render(stage, gl_ctx, size=32, sh_per_vertex=per_vertex)
        assert_close(img[8:24, 8:24], np.broadcast_to(up, (16, 16, 3)), rtol=0.01, what=f"per_vertex={per_vertex}")


# -- transforms and radiometry -------------------------------------------------------------------

STUDIO = ENV / "studio.exr"


def test_rotating_the_dome_rotates_the_lighting(tmp_path, gl_ctx):
    """xformOp:rotateY 90 on a textured dome renders as the unrotated dome with sh.rotate'd
    coefficients (1e-4), and not as the unrotated dome."""
    rotated = dome(texture(STUDIO), "float xformOp:rotateY = 90", 'uniform token[] xformOpOrder = ["xformOp:rotateY"]')
    img, r = render(sphere_stage(tmp_path / "a", rotated), gl_ctx)
    turned = sh.rotate(sh.project(envmap.read_latlong(STUDIO), 2), rotation_y(90.0))
    reference, _ = render(sphere_stage(tmp_path / "b", dome(coefficients(turned))), gl_ctx)
    unrotated, _ = render(sphere_stage(tmp_path / "c", dome(texture(STUDIO))), gl_ctx)
    _, kept = sphere_normals(r)
    assert_close(img[kept], reference[kept], rtol=1e-4, what="rotated dome")
    assert np.abs(img[kept] - unrotated[kept]).max() > 0.2 * unrotated[kept].max()
    normals, _ = sphere_normals(r)
    assert_close(img[kept], (sh.irradiance(turned, normals) / math.pi)[kept], rtol=0.01, what="rotated closed form")


SKY = ENV / "sky.exr"
# UsdLux DomeLight_1 (usdLux/schema.usda): with poleAxis Z the map's top pole (+pi/2 latitude) is
# the dome's +Z and latitude 0, longitude 0 its -Y: a +90 degree turn about X of the Y-up map. The
# dome's transform includes the stage's Z-up -> Y-up conversion (-90 about X), so in Luces's world:
POLE_CASES = {  # (stage upAxis, poleAxis): rotation of the map in the Y-up world
    ("Y", "scene"): np.eye(3),
    ("Y", "Y"): np.eye(3),
    ("Y", "Z"): rotation_x(90.0),
    ("Z", "scene"): np.eye(3),  # the top pole follows the stage's up axis: our +Y
    ("Z", "Z"): np.eye(3),
    ("Z", "Y"): rotation_x(-90.0),  # the stage's +Y is our -Z
}


@pytest.mark.parametrize("up, pole", list(POLE_CASES), ids=lambda v: str(v))
def test_pole_axis_orients_the_map(tmp_path, gl_ctx, up, pole):
    """The sky's zenith is where UsdLux puts the top pole: irradiance of the turned map within 1%."""
    eye = (0.0, 0.0, 4.0) if up == "Y" else (0.0, -4.0, 0.0)  # the camera in stage coordinates
    img, r = render(sphere_stage(tmp_path, dome(texture(SKY), f'uniform token poleAxis = "{pole}"'), up=up,
                                 eye=eye), gl_ctx)
    normals, kept = sphere_normals(r)
    expected = sh.irradiance(sh.rotate(sh.project(envmap.read_latlong(SKY), 2), POLE_CASES[up, pole]), normals)
    assert_close(img[kept], expected[kept] / math.pi, rtol=0.01, what=f"upAxis {up}, poleAxis {pole}")


def test_intensity_exposure_colour_and_diffuse_scale_the_sh_term(tmp_path, gl_ctx):
    """L = intensity * 2^exposure * color scales every coefficient, and inputs:diffuse the diffuse
    lobe: the render scales with their product (1e-4)."""
    base, r = render(sphere_stage(tmp_path / "a", dome(texture(STUDIO))), gl_ctx)
    color = (1.0, 0.5, 0.25)
    scaled, _ = render(sphere_stage(tmp_path / "b", dome(texture(STUDIO), intensity=3.0, exposure=-1.0,
                                                            color=color, diffuse=0.5)), gl_ctx)
    _, kept = sphere_normals(r)
    assert_close(scaled[kept], (base * 0.75 * np.array(color))[kept], rtol=1e-4, what="scaled dome")


def test_two_domes_add(tmp_path, gl_ctx):
    """Two SH domes (a texture and the preset) sum their irradiance."""
    both, r = render(sphere_stage(tmp_path / "a", dome(texture(STUDIO)), dome(PRESET, path="/Dome2")), gl_ctx)
    studio, _ = render(sphere_stage(tmp_path / "b", dome(texture(STUDIO))), gl_ctx)
    grace, _ = render(sphere_stage(tmp_path / "c", dome(PRESET)), gl_ctx)
    _, kept = sphere_normals(r)
    assert_close(both[kept], (studio + grace)[kept], rtol=1e-4, what="two domes")


# -- what is compiled ----------------------------------------------------------------------------

@pytest.mark.parametrize("case, lights, compiled", [
    ("no-dome", [light("DistantLight", "/Sun", None, intensity=1.0)], False),
    ("constant-dome", [dome(intensity=0.5)], False),
    ("textured-dome", [dome(texture(STUDIO))], True),
    ("preset-dome", [dome(PRESET)], True),
])
def test_sh_code_only_when_a_dome_needs_it(tmp_path, gl_ctx, case, lights, compiled):
    img, r = render(sphere_stage(tmp_path, *lights), gl_ctx, size=32)
    assert ("SH_LIGHTING" in r.plan.defines) == compiled
    assert (r.program.get("SHBlock", None) is not None) == compiled
    assert (r.sh_ubo is not None) == compiled
    if case == "constant-dome":  # the ambient term: albedo 1 gives L itself
        normals, kept = sphere_normals(r)
        assert_close(img[kept], np.full_like(img[kept], 0.5), rtol=1e-5, what="constant dome")


# -- projection cache ----------------------------------------------------------------------------

def test_second_load_is_a_cache_hit(tmp_path, cache_dir):
    stage = sphere_stage(tmp_path, dome(texture(STUDIO)))
    first = load(stage)
    assert (first.environment_stats.projections, first.environment_stats.cache_hits) == (1, 0)
    assert len(list((cache_dir / "sh").glob("*.npy"))) == 1
    second = load(stage)
    assert (second.environment_stats.projections, second.environment_stats.cache_hits) == (1, 1)
    assert np.array_equal(first.lights[0].dome.radiance_sh, second.lights[0].dome.radiance_sh)
    assert np.allclose(second.lights[0].dome.radiance_sh, sh.project(envmap.read_latlong(STUDIO), 2), atol=1e-12)


# -- sun extraction ------------------------------------------------------------------------------

def test_sun_extraction_adds_a_shadowed_sun_and_lowers_the_error(tmp_path, gl_ctx):
    """On sun_sky.exr (sun 10^4 x the sky): without extraction the 9 coefficients ring; with it the
    sun is a DistantLight with a shadow map and the rendered irradiance is far closer to brute force."""
    sun_sky = ENV / "sun_sky.exr"
    eye = (3.46, 0.0, -2.0)  # at right angles to the sun: the terminator runs down the middle
    plain, r_plain = render(sphere_stage(tmp_path / "a", dome(texture(sun_sky)), eye=eye), gl_ctx)
    split, r = render(sphere_stage(tmp_path / "b", dome(texture(sun_sky), "bool luces:sh:extractSun = 1"), eye=eye),
                      gl_ctx)
    suns = [light for light in r.scene.lights if light.path == "/Dome/extractedSun"]
    assert len(suns) == 1 and suns[0].kind == DISTANT and r.scene.environment_stats.suns == 1
    assert [s.path for s in r.plan.shadowed] == ["/Dome/extractedSun"] and "SHADOWS" in r.plan.defines
    assert not r_plain.plan.shadowed
    normals, kept = sphere_normals(r)
    truth = sh.brute_force_irradiance(envmap.read_latlong(sun_sky), normals[kept])
    error_plain = relative_rmse(plain[kept] * math.pi, truth)
    error_split = relative_rmse(split[kept] * math.pi, truth)
    print(f"\nsun_sky sphere, relative RMSE against brute force: SH only {error_plain:.2%}, "
          f"sun extracted {error_split:.2%}")
    assert error_split < 0.05 and error_split < error_plain / 5


def test_extracted_sun_turns_and_scales_with_the_dome(tmp_path):
    """The DistantLight points (+Z) where the rotated dome's sun is, with E = intensity * sun.irradiance."""
    sun_sky = ENV / "sun_sky.exr"
    lines = (texture(sun_sky), "bool luces:sh:extractSun = 1", "float xformOp:rotateY = 90",
             'uniform token[] xformOpOrder = ["xformOp:rotateY"]')
    scene = load(sphere_stage(tmp_path, dome(*lines, intensity=2.0)))
    found, _ = sh.extract_sun(envmap.read_latlong(sun_sky))
    (sun,) = [light for light in scene.lights if light.kind == DISTANT]
    state = frame_state(scene, 1.0).lights[scene.lights.index(sun)]
    assert np.allclose(np.asarray(state.transform)[:3, 2], rotation_y(90.0) @ found.direction, atol=1e-9)
    assert np.allclose(state.emission.rgb, 2.0 * found.irradiance, rtol=1e-6)
    assert math.isclose(float(state.angle), found.angle, rel_tol=1e-6)


# -- bad input through `luces render` ------------------------------------------------------------

def _nan_map(folder: Path) -> Path:
    pixels = np.ones((8, 16, 3), np.float32)
    pixels[2, 3, 0] = np.nan
    return write_exr(folder / "nan.exr", pixels)


def _garbage(folder: Path) -> Path:
    path = folder / "garbage.exr"
    path.write_bytes(b"this is not an OpenEXR file " * 16)
    return path


BAD = {  # case: (dome lines given the folder, what the message must say, the file it must name)
    # (maps of other sizes and formats, and missing maps: tests/test_usd_lights_wild_dome.py)
    "unknown-format": (lambda f: [texture(STUDIO), 'token inputs:texture:format = "octahedral"'],
                       "inputs:texture:format is 'octahedral', not a UsdLux map format", "scene.usda"),
    "unreadable-texture": (lambda f: [texture(_garbage(f))], "cannot be read", "garbage.exr"),
    "nan-pixels": (lambda f: [texture(_nan_map(f))], "1 pixels with NaN or inf (first at x=3, y=2)", "nan.exr"),
    "coefficients-wrong-length": (lambda f: [coefficients(np.ones((8, 3)))],
                                  "24 numbers are not a whole set of SH coefficients", "scene.usda"),
    "unknown-preset": (lambda f: ['string luces:sh:preset = "st_peters"'],
                       "unknown SH preset 'st_peters' (use one of: grace_cathedral, old_town_square)", "scene.usda"),
    "order-7": (lambda f: [texture(STUDIO), "int luces:sh:order = 7"], "luces:sh:order 7 is outside 0..4",
                "scene.usda"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_environment_input_through_luces_render(tmp_path, capsys, case):
    """One error line naming the DomeLight prim and the file (texture or scene), exit code 1,
    no traceback, no frame written."""
    lines, message, named = BAD[case]
    stage = sphere_stage(tmp_path, dome(*lines(tmp_path)))
    out = tmp_path / "out" / "f.####.exr"
    code = main(["render", str(stage), "-o", str(out), "--width", "32", "--height", "32", "--quiet"])
    err = capsys.readouterr().err
    errors = [ln for ln in err.splitlines() if "error" in ln]
    assert code == 1 and "Traceback" not in err and len(errors) == 1, err
    assert "/Dome" in errors[0] and message in errors[0] and named in errors[0], errors[0]
    assert not out.parent.exists() or not list(out.parent.iterdir())
