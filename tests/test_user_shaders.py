"""User shaders (docs/shaders.md): the three hooks, bound from USD and JSON, fed uniforms from
attributes, data files, textures and scripts; rendered for real and checked against numpy."""
from __future__ import annotations

import json
import logging
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

import renderer
from renderer.cli import main
from renderer.errors import SceneError, ShaderError
from renderer.frame_loop import Renderer, RenderSettings
from renderer.resources import shaders_dir
from renderer.scene.camera import projection_matrix, view_matrix
from renderer.scene.frame import camera_state

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "shaders"
SIZE = 64
SUN_DIR = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])  # towards the light


def _sun_rotation() -> tuple[float, float]:
    """rotateXYZ (x, y) in degrees that turn -Z (a DistantLight's emission) into -SUN_DIR."""
    d = -SUN_DIR
    pitch = math.degrees(math.asin(d[1]))
    yaw = math.degrees(math.atan2(-d[0], -d[2]))
    return pitch, yaw


def stage(folder: Path, material: str = "", light: str = "", ground: bool = False, extra: str = "",
          name: str = "scene.usda", shadow: bool = False, end: int = 1) -> Path:
    """A unit sphere (material /World/Looks/M, with ``material`` lines), optionally on a ground,
    under one distant light of irradiance 2 from SUN_DIR (with ``light`` lines)."""
    pitch, yaw = _sun_rotation()
    ground_prim = """
    def Mesh "Ground" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-3, -1, 3), (3, -1, 3), (3, -1, -3), (-3, -1, -3)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/G>
    }
    def Material "G" {}
""" if ground else ""
    text = f"""#usda 1.0
(
    startTimeCode = 1
    endTimeCode = {end}
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "World"
{{
    def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"])
    {{
        double radius = 1
        rel material:binding = </World/Looks/M>
    }}
    {ground_prim}
    def Scope "Looks"
    {{
        def Material "M"
        {{
            token outputs:surface.connect = </World/Looks/M/S.outputs:surface>
            {material}
            def Shader "S"
            {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.6, 0.4, 0.2)
                token outputs:surface
            }}
        }}
    }}
    def DistantLight "Sun" (prepend apiSchemas = ["ShadowAPI"])
    {{
        float inputs:angle = 0
        float inputs:intensity = 2
        bool inputs:shadow:enable = {int(shadow)}
        float3 xformOp:rotateXYZ = ({pitch}, {yaw}, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
        {light}
    }}
    def Camera "Camera"
    {{
        float focalLength = 30
        float horizontalAperture = 36
        float verticalAperture = 36
        double3 xformOp:translate = (0, 0, 2.8)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    {extra}
}}
"""
    path = folder / name
    path.write_text(text)
    return path


def render(path: Path, gl_ctx, frames=(1.0,), **settings) -> tuple[Renderer, list[np.ndarray]]:
    r = Renderer(renderer.load(path), RenderSettings(width=SIZE, height=SIZE, **settings), gl_ctx, list(frames))
    images = [r.frame(t) for t in frames]
    return r, images


def copy_example(folder: Path, name: str) -> Path:
    shutil.copy(EXAMPLES / name, folder / name)
    return folder / name


# -- the built-in models and filters, bound as user files, render bit-identically -------------

@pytest.mark.parametrize("model, specular", [("blinn_phong", None), ("phong", "phong")])
def test_built_in_surface_model_as_a_user_file_is_bit_identical(tmp_path, gl_ctx, model, specular):
    shutil.copy(shaders_dir() / "models" / f"{model}.glsl", tmp_path / f"my_{model}.glsl")
    lobe = "float inputs:roughness = 0.3\n color3f inputs:specularColor = (0.5, 0.5, 0.5)"
    plain = stage(tmp_path, name="plain.usda", ground=True, shadow=True)
    bound = stage(tmp_path, f"uniform asset luces:shader:surface = @my_{model}.glsl@", name="bound.usda",
                  ground=True, shadow=True)
    for path in (plain, bound):
        path.write_text(path.read_text().replace('color3f inputs:diffuseColor = (0.6, 0.4, 0.2)',
                                                 'color3f inputs:diffuseColor = (0.6, 0.4, 0.2)\n' + lobe))
    _, (a,) = render(plain, gl_ctx, specular_model=specular)
    r, (b,) = render(bound, gl_ctx, specular_model=specular)
    assert a[..., :3].max() > 0.05
    assert np.array_equal(a, b)
    # the copy's GLSL is the built-in's, so it is the same program: cached by its sources' hash
    assert r.main_pass.program_for(0) is r.main_pass.program_for(None) and r.registry.compiles == 2


@pytest.mark.parametrize("filt", ["hard", "pcf", "pcss"])
def test_built_in_shadow_filter_as_a_user_file_is_bit_identical(tmp_path, gl_ctx, filt):
    shutil.copy(shaders_dir() / "filters" / f"{filt}.glsl", tmp_path / f"my_{filt}.glsl")
    setting = f'uniform token luces:shadow:filter = "{filt}"'
    plain = stage(tmp_path, light=setting, ground=True, shadow=True, name="plain.usda")
    bound = stage(tmp_path, light=f"{setting}\n uniform asset luces:shader:shadowFilter = @my_{filt}.glsl@",
                  ground=True, shadow=True, name="bound.usda")
    _, (a,) = render(plain, gl_ctx)
    r, (b,) = render(bound, gl_ctx)
    shadowed = a[..., :3].sum(axis=2)
    assert (shadowed > 0).mean() > 0.3 and np.any((shadowed == 0) & (a[..., 3] > 0))  # a shadow is there
    assert np.array_equal(a, b)
    assert r.registry.copies("shadowFilter")


def test_lights_with_user_filters_take_no_compiled_slot(tmp_path, gl_ctx):
    """The plan compiles built-in filters into the first shadowed slots (SHADOW_SLOT_FILTERS); a
    light whose filter is a user copy (its code is the registry's) is left out of them and shaded in
    the slots after, with its own code, and no slot is left inert for it: the frame is the
    built-in one's, the lights summed in another order."""
    shutil.copy(shaders_dir() / "filters" / "pcf.glsl", tmp_path / "my_pcf.glsl")
    bind = "uniform asset luces:shader:shadowFilter = @my_pcf.glsl@"

    def lamp(lines: str = "") -> str:
        return f"""def SphereLight "Lamp" (prepend apiSchemas = ["ShadowAPI"])
    {{
        float inputs:intensity = 3
        bool inputs:shadow:enable = 1
        bool treatAsPoint = 1
        double3 xformOp:translate = (1.5, 2.5, 1.5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        {lines}
    }}"""
    plain = stage(tmp_path, ground=True, shadow=True, extra=lamp(), name="plain.usda")
    bound = stage(tmp_path, light=bind, ground=True, shadow=True, extra=lamp(bind), name="bound.usda")
    r, (a,) = render(plain, gl_ctx)
    assert r.plan.variant.shadow_slot_filters == (1,)
    r, (b,) = render(bound, gl_ctx)
    assert r.plan.variant.shadow_slot_filters == ()
    assert [light.path if light else None for light, _ in r.main_pass.slots] == ["/World/Sun", "/World/Lamp"]
    assert np.any(a[..., :3] == 0) and np.allclose(a, b, rtol=1e-6, atol=1e-7)


# -- the examples, against numpy ---------------------------------------------------------------

def toon_expected(normals: np.ndarray, bands: float) -> np.ndarray:
    """toon.glsl's diffuse term for one distant light of irradiance 2, no highlight."""
    lambert = np.clip(normals @ SUN_DIR, 0.0, None)
    return np.asarray([0.6, 0.4, 0.2]) / math.pi * 2.0 * (np.ceil(lambert * bands) / bands)[..., None]


def test_toon_bands_are_exactly_the_formula(tmp_path, gl_ctx):
    copy_example(tmp_path, "toon.glsl")
    path = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        float luces:shader:uniform:u_bands = 4
        float luces:shader:uniform:u_highlight = 2
        color3f luces:shader:uniform:u_highlight_color = (1, 1, 1)""")
    _, (img,) = render(path, gl_ctx, aovs=("N",))
    inside = img[..., 3] > 0
    normals = img[..., 4:7][inside].astype(np.float64)
    lambert = normals @ SUN_DIR
    # away from band edges, where the interpolated normal and the exact one may fall either side
    clear = np.abs(lambert * 4 - np.round(lambert * 4)) > 0.02
    expected = toon_expected(normals, 4)
    got = img[..., :3][inside]
    assert clear.sum() > 0.8 * inside.sum() > 1000
    np.testing.assert_allclose(got[clear], expected[clear], rtol=2e-5, atol=1e-6)
    levels = np.unique(np.round(got[clear][:, 0] / (0.6 / math.pi * 2.0) * 4))
    assert set(levels) == {0.0, 1.0, 2.0, 3.0, 4.0}  # four lit bands and the dark side


def test_an_animated_uniform_changes_the_image_at_its_frame(tmp_path, gl_ctx):
    copy_example(tmp_path, "toon.glsl")
    path = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        float luces:shader:uniform:u_bands.timeSamples = { 1: 3, 2: 3, 3: 6 }
        float luces:shader:uniform:u_highlight = 2
        color3f luces:shader:uniform:u_highlight_color = (1, 1, 1)
        uniform token interpolation = "held" """.replace('uniform token interpolation = "held" ', ''), end=3)
    path.write_text(path.read_text().replace("    metersPerUnit = 1", '    metersPerUnit = 1\n    interpolation = "held"'))
    r, (f1, f2, f3) = render(path, gl_ctx, frames=(1.0, 2.0, 3.0), aovs=("N",))
    compiles = r.registry.compiles
    assert np.array_equal(f1, f2) and not np.array_equal(f2, f3)
    inside = f3[..., 3] > 0
    normals = f3[..., 4:7][inside].astype(np.float64)
    lambert = normals @ SUN_DIR
    clear = np.abs(lambert * 6 - np.round(lambert * 6)) > 0.02
    np.testing.assert_allclose(f3[..., :3][inside][clear], toon_expected(normals, 6)[clear], rtol=2e-5, atol=1e-6)
    r.frame(1.0)
    assert r.registry.compiles == compiles  # a uniform's change is no recompile


def test_the_attribute_wins_over_the_data_file(tmp_path, gl_ctx):
    """docs/shaders.md: a script's value > the prim's attribute > the data file's."""
    copy_example(tmp_path, "toon.glsl")
    (tmp_path / "params.json").write_text(json.dumps({"u_bands": 2, "u_highlight": 2, "u_highlight_color": [1, 1, 1]}))
    both = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        asset luces:shader:data = @params.json@
        float luces:shader:uniform:u_bands = 5""", name="both.usda")
    attr_only = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        float luces:shader:uniform:u_bands = 5
        float luces:shader:uniform:u_highlight = 2
        color3f luces:shader:uniform:u_highlight_color = (1, 1, 1)""", name="attr.usda")
    data_only = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        asset luces:shader:data = @params.json@""", name="data.usda")
    _, (a,) = render(both, gl_ctx)
    _, (b,) = render(attr_only, gl_ctx)
    _, (c,) = render(data_only, gl_ctx)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    r, _ = render(both, gl_ctx)
    r.registry.set_uniform("/World/Looks/M", "u_bands", 2)  # the script over both
    assert np.array_equal(r.frame(1.0), c)


def test_per_frame_values_from_a_data_file(tmp_path, gl_ctx):
    copy_example(tmp_path, "toon.glsl")
    (tmp_path / "params.json").write_text(json.dumps(
        {"u_bands": {"frames": [2, 2, 7]}, "u_highlight": 2, "u_highlight_color": [1, 1, 1]}))
    path = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        asset luces:shader:data = @params.json@""", end=3)
    _, (f1, f2, f3) = render(path, gl_ctx, frames=(1.0, 2.0, 3.0))
    assert np.array_equal(f1, f2) and not np.array_equal(f2, f3)


def test_a_gobo_lands_where_its_projection_says(tmp_path, gl_ctx):
    """A 2x2 slide (white, black / black, white) projected straight down onto a ground seen from
    above: each quadrant's centre is lit or dark as the slide says."""
    copy_example(tmp_path, "gobo.glsl")
    slide = np.array([[[1, 1, 1], [0, 0, 0]], [[0, 0, 0], [1, 1, 1]]], dtype=np.float32)  # rows top first
    out = oiio.ImageOutput.create(str(tmp_path / "slide.exr"))
    out.open(str(tmp_path / "slide.exr"), oiio.ImageSpec(2, 2, 3, "float"))
    out.write_image(slide)
    out.close()
    # world (x, z) in [-2, 2]^2 -> clip xy; clip x = x / 2, clip y = -z / 2 (so image top is -z)
    projection = np.zeros((4, 4))
    projection[0, 0], projection[1, 2], projection[3, 3] = 0.5, -0.5, 1.0
    rows = ", ".join("(" + ", ".join(repr(float(v)) for v in projection[:, c]) + ")" for c in range(4))
    path = stage(tmp_path, light=f"""uniform asset luces:shader:light = @gobo.glsl@
        asset luces:shader:uniform:u_gobo = @slide.exr@
        matrix4d luces:shader:uniform:u_gobo_projection = ({rows})""", ground=True)
    text = path.read_text()
    text = text.replace('double radius = 1', 'double radius = 0.01')  # only the ground matters here
    text = text.replace("double3 xformOp:translate = (0, 0, 2.8)",
                        "double3 xformOp:translate = (0, 6, 0)\n        float3 xformOp:rotateXYZ = (-90, 0, 0)")
    text = text.replace('uniform token[] xformOpOrder = ["xformOp:translate"]',
                        'uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]')
    path.write_text(text)
    r, (img,) = render(path, gl_ctx)
    cam = camera_state(r.camera, 1.0)
    clip_of = projection_matrix(cam, 1.0, 0.1, 100.0) @ view_matrix(cam)
    values = {}
    for x, z in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
        clip = clip_of @ np.array([x, -1.0, z, 1.0])
        px = int((clip[0] / clip[3] * 0.5 + 0.5) * SIZE)
        py = int((0.5 - clip[1] / clip[3] * 0.5) * SIZE)
        values[x, z] = img[py, px, :3].max()
    lit = min(values[-1, -1], values[1, 1])
    assert lit > 0.05
    # the texel centres, give or take the pixel centre's distance from them (bilinear)
    assert values[1, -1] < 0.05 * lit and values[-1, 1] < 0.05 * lit
    outside = clip_of @ np.array([2.6, -1.0, 0.0, 1.0])  # beyond the slide: no light at all
    assert img[int((0.5 - outside[1] / outside[3] * 0.5) * SIZE), int((outside[0] / outside[3] * 0.5 + 0.5) * SIZE),
               :3].max() == 0.0


def test_a_constant_half_filter_halves_the_light_exactly(tmp_path, gl_ctx):
    (tmp_path / "half.glsl").write_text("float luces_shadow_filter(ShadowLookup s) { return 0.5; }\n")
    half = stage(tmp_path, light="uniform asset luces:shader:shadowFilter = @half.glsl@", ground=True,
                 shadow=True, name="half.usda")
    unshadowed = stage(tmp_path, ground=True, shadow=False, name="none.usda")
    _, (a,) = render(half, gl_ctx)
    _, (b,) = render(unshadowed, gl_ctx)
    lit = b[..., :3] > 1e-3
    assert lit.mean() > 0.3
    np.testing.assert_allclose(a[..., :3][lit], 0.5 * b[..., :3][lit], rtol=1e-6)


def test_two_surface_models_are_two_variants_and_no_recompile_later(tmp_path, gl_ctx):
    copy_example(tmp_path, "toon.glsl")
    copy_example(tmp_path, "oren_nayar.glsl")
    path = stage(tmp_path, """uniform asset luces:shader:surface = @toon.glsl@
        float luces:shader:uniform:u_bands = 3
        float luces:shader:uniform:u_highlight = 0.97
        color3f luces:shader:uniform:u_highlight_color = (1, 1, 1)""", ground=True, shadow=True)
    path.write_text(path.read_text().replace('def Material "G" {}', '''def Material "G"
    {
        uniform asset luces:shader:surface = @oren_nayar.glsl@
        float luces:shader:uniform:u_sigma = 0.5
    }'''))
    r, (first, _) = render(path, gl_ctx, frames=(1.0, 2.0))
    compiles = r.registry.compiles
    assert compiles == 4  # the built-in model, toon, Oren-Nayar, depth
    second = r.frame(2.0)
    assert r.registry.compiles == compiles and np.array_equal(first, second)
    assert first[..., :3].max() > 0.05


def test_oren_nayar_with_zero_roughness_is_lambert(tmp_path, gl_ctx):
    copy_example(tmp_path, "oren_nayar.glsl")
    path = stage(tmp_path, """uniform asset luces:shader:surface = @oren_nayar.glsl@
        float luces:shader:uniform:u_sigma = 0""")
    _, (img,) = render(path, gl_ctx, aovs=("N",))
    inside = img[..., 3] > 0
    normals = img[..., 4:7][inside].astype(np.float64)
    expected = np.asarray([0.6, 0.4, 0.2]) / math.pi * 2.0 * np.clip(normals @ SUN_DIR, 0, None)[..., None]
    np.testing.assert_allclose(img[..., :3][inside], expected, rtol=1e-4, atol=2e-6)


# -- the Python API --------------------------------------------------------------------------------

def test_attach_and_set_uniform_hold_from_the_next_frame(tmp_path, gl_ctx):
    path = stage(tmp_path, ground=True, shadow=True)
    r, (before,) = render(path, gl_ctx)
    toon = r.registry.load_shader("surface", EXAMPLES / "toon.glsl")
    assert set(toon.uniforms) == {"u_bands", "u_highlight", "u_highlight_color"}
    r.registry.attach("/World/Looks/M", toon, uniforms={"u_bands": 2, "u_highlight": 2.0,
                                                         "u_highlight_color": [1, 1, 1]})
    two = r.frame(1.0)
    assert not np.array_equal(before, two)
    r.registry.set_uniform("/World/Looks/M", "u_bands", 8)
    eight = r.frame(1.0)
    assert not np.array_equal(two, eight)
    half = r.registry.load_shader("shadowFilter", _write(tmp_path / "h.glsl",
                                                          "float luces_shadow_filter(ShadowLookup s) { return 0.0; }"))
    sun = r.scene_light_ids[0]
    r.registry.attach(sun, half)
    dark = r.frame(1.0)
    assert dark[..., :3].max() == 0.0  # every pixel shadowed: no ambient, one light
    with pytest.raises(renderer.errors.UsageError, match="declares uniform 'u_nope'"):
        r.registry.set_uniform("/World/Looks/M", "u_nope", 1)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- JSON scenes and render jobs --------------------------------------------------------------------

def test_json_scene_binds_shaders_and_a_job_remaps_them(tmp_path, gl_ctx):
    copy_example(tmp_path, "toon.glsl")
    scene = json.loads((Path(__file__).resolve().parents[1] / "scenes" / "courtyard_small.json").read_text())
    scene["materials"][0]["shaders"] = {"surface": "toon.glsl"}
    scene["materials"][0]["uniforms"] = {"u_bands": {"keyframes": [{"time": 1, "value": 2}, {"time": 2, "value": 5}],
                                                     "interpolation": "step"},
                                         "u_highlight": 0.98, "u_highlight_color": [0.5, 0.5, 0.5]}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    loaded = renderer.load(tmp_path / "scene.json")
    binding = loaded.materials[0].shaders["surface"]
    assert binding.values["u_bands"].at(1.5)[0] == 2.0
    _write(tmp_path / "flat.glsl", "vec3 luces_shade(Surface s, LightSample l) { return vec3(0.0); }")
    job = {"version": 1, "scene": "scene.json", "render": {"shaders": {"toon.glsl": "flat.glsl"}}}
    (tmp_path / "job.json").write_text(json.dumps(job))
    scene2, settings = renderer.load_with_settings(tmp_path / "job.json")
    from renderer.commands.job import job_settings
    rs = job_settings(scene2, settings, width=SIZE, height=SIZE)
    assert rs.shader_remap == {"toon.glsl": str(tmp_path / "flat.glsl")}
    r = Renderer(scene2, rs, gl_ctx)
    assert r.registry.surfaces[0].source.path == tmp_path / "flat.glsl"


def test_a_shader_inside_a_usdz_package(tmp_path, gl_ctx):
    folder = tmp_path / "pkg"
    folder.mkdir()
    copy_example(folder, "toon.glsl")
    stage(folder, """uniform asset luces:shader:surface = @toon.glsl@
        float luces:shader:uniform:u_bands = 3
        float luces:shader:uniform:u_highlight = 2
        color3f luces:shader:uniform:u_highlight_color = (1, 1, 1)""", name="root.usda")
    package = tmp_path / "ball.usdz"
    with zipfile.ZipFile(package, "w", zipfile.ZIP_STORED) as z:  # usdz: root layer first, stored
        z.write(folder / "root.usda", "root.usda")
        z.write(folder / "toon.glsl", "toon.glsl")
    _, (from_package,) = render(package, gl_ctx)
    _, (from_folder,) = render(folder / "root.usda", gl_ctx)
    assert np.array_equal(from_package, from_folder)


# -- bad input: located errors, no traceback --------------------------------------------------------

def _bound_to(tmp_path: Path, text: bytes | str, uniforms: str = "") -> Path:
    data = text.encode() if isinstance(text, str) else text
    (tmp_path / "user.glsl").write_bytes(data)
    return stage(tmp_path, f"uniform asset luces:shader:surface = @user.glsl@\n{uniforms}")


@pytest.mark.parametrize("content, message", [
    (b"", "shader file is empty"),
    (b"\xff\xfe bad", "not UTF-8"),
    ("vec3 shade(Surface s, LightSample l) { return vec3(0.0); }", "defines no luces_shade"),
    ("vec3 luces_shade(Surface s) { return vec3(0.0); }", r"wrong signature.*expected vec3 luces_shade\(Surface s, LightSample l\)"),
    ("float luces_shade(Surface s, LightSample l) { return 0.0; }", "wrong signature"),
])
def test_unusable_shader_files_are_located_errors(tmp_path, gl_ctx, content, message):
    path = _bound_to(tmp_path, content)
    with pytest.raises(ShaderError, match=message) as info:
        render(path, gl_ctx)
    assert info.value.file == str(tmp_path / "user.glsl")


def test_a_missing_shader_file_names_the_prim_and_the_search_paths(tmp_path, gl_ctx):
    path = stage(tmp_path, "uniform asset luces:shader:surface = @nowhere.glsl@")
    with pytest.raises(ShaderError, match="'.*nowhere.glsl' not found") as info:
        render(path, gl_ctx)
    assert "/World/Looks/M.luces:shader:surface" in str(info.value) and "--shader-path" in str(info.value)


def test_a_glsl_error_points_at_the_users_file_and_line(tmp_path, gl_ctx):
    path = _bound_to(tmp_path, "// toon, broken\n\nvec3 luces_shade(Surface s, LightSample l) {\n"
                               "    return s.diffuse_color * undefined_thing;\n}\n")
    with pytest.raises(ShaderError) as info:
        render(path, gl_ctx)
    assert info.value.file == str(tmp_path / "user.glsl") and info.value.line == 4


def test_an_include_cycle_in_a_user_file(tmp_path, gl_ctx):
    _write(tmp_path / "a.glsl", '#include "b.glsl"\n')
    _write(tmp_path / "b.glsl", '#include "a.glsl"\n')
    path = _bound_to(tmp_path, '#include "a.glsl"\nvec3 luces_shade(Surface s, LightSample l) { return vec3(0.0); }\n')
    with pytest.raises(ShaderError, match="circular #include"):
        render(path, gl_ctx)


TOON_VALUES = """float luces:shader:uniform:u_highlight = 2
        color3f luces:shader:uniform:u_highlight_color = (1, 1, 1)"""


@pytest.mark.parametrize("uniforms, message", [
    (TOON_VALUES, r"uniform float u_bands has no value at /World/Looks/M"),
    (TOON_VALUES + "\n int luces:shader:uniform:u_bands = 3\n", None),  # an int feeds a float
    (TOON_VALUES + "\n bool luces:shader:uniform:u_bands = 1\n", r"float u_bands gets a bool value"),
    (TOON_VALUES + "\n float2 luces:shader:uniform:u_bands = (1, 2)\n", r"u_bands needs 1 numbers; .* gives 2"),
])
def test_uniform_values_are_checked_against_the_declarations(tmp_path, gl_ctx, uniforms, message):
    copy_example(tmp_path, "toon.glsl")
    path = stage(tmp_path, f"uniform asset luces:shader:surface = @toon.glsl@\n{uniforms}")
    if message is None:
        render(path, gl_ctx)
        return
    with pytest.raises(ShaderError, match=message) as info:
        render(path, gl_ctx)
    assert info.value.file == str(tmp_path / "toon.glsl") and info.value.line


def test_an_array_of_the_wrong_length(tmp_path, gl_ctx):
    path = _bound_to(tmp_path, "uniform float u_w[3];\nvec3 luces_shade(Surface s, LightSample l) "
                               "{ return l.irradiance * (u_w[0] + u_w[1] + u_w[2]); }\n",
                     "float[] luces:shader:uniform:u_w = [1, 2]")
    with pytest.raises(ShaderError, match=r"float u_w\[3\] needs 3 numbers; .* gives 2"):
        render(path, gl_ctx)
    path = _bound_to(tmp_path, (tmp_path / "user.glsl").read_text(), "float[] luces:shader:uniform:u_w = [0.1, 0.2, 0.3]")
    _, (img,) = render(path, gl_ctx)
    assert img[..., :3].max() > 0


def test_a_data_file_that_is_not_json(tmp_path, gl_ctx):
    copy_example(tmp_path, "toon.glsl")
    _write(tmp_path / "params.json", "{ u_bands: 3 ")
    path = stage(tmp_path, "uniform asset luces:shader:surface = @toon.glsl@\n asset luces:shader:data = @params.json@")
    with pytest.raises(SceneError, match="is not JSON") as info:
        renderer.load(path)
    assert "/World/Looks/M.luces:shader:data" in str(info.value)


def test_a_shader_outside_every_search_path_is_refused(tmp_path, gl_ctx):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    copy_example(elsewhere, "toon.glsl")
    scene_dir = tmp_path / "shot"
    scene_dir.mkdir()
    path = stage(scene_dir, f"uniform asset luces:shader:surface = @{elsewhere / 'toon.glsl'}@\n{TOON_VALUES}\n"
                            "float luces:shader:uniform:u_bands = 3")
    with pytest.raises(ShaderError, match="outside the scene's folder and every shader search path"):
        render(path, gl_ctx)
    render(path, gl_ctx, shader_paths=(str(elsewhere),))  # named as a search path: accepted


def test_a_bare_name_is_found_on_a_shader_path(tmp_path, gl_ctx):
    lib = tmp_path / "lib"
    lib.mkdir()
    copy_example(lib, "toon.glsl")
    path = stage(tmp_path, f"uniform asset luces:shader:surface = @toon.glsl@\n{TOON_VALUES}\n"
                           "float luces:shader:uniform:u_bands = 3")
    _, (img,) = render(path, gl_ctx, shader_paths=(str(lib),))
    assert img[..., :3].max() > 0


def test_a_texture_uniform_pointing_at_a_missing_image(tmp_path, gl_ctx):
    copy_example(tmp_path, "gobo.glsl")
    path = stage(tmp_path, light="""uniform asset luces:shader:light = @gobo.glsl@
        asset luces:shader:uniform:u_gobo = @missing.png@
        matrix4d luces:shader:uniform:u_gobo_projection = ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))""")
    with pytest.raises(ShaderError, match="texture for uniform sampler2D u_gobo not found: .*missing.png") as info:
        render(path, gl_ctx)
    assert "/World/Sun" in str(info.value)


def test_unused_and_unknown_values_are_warned_about(tmp_path, gl_ctx, caplog):
    path = _bound_to(tmp_path, "uniform float u_unused;\nvec3 luces_shade(Surface s, LightSample l) "
                               "{ return l.irradiance * s.diffuse_color; }\n",
                     "float luces:shader:uniform:u_unused = 1\n float luces:shader:uniform:u_typo = 2")
    with caplog.at_level(logging.WARNING, logger="luces"):
        render(path, gl_ctx)
    text = caplog.text
    assert "'u_typo' is not a uniform of" in text and "uniform 'u_unused' of user.glsl is optimised away" in text


def test_the_cli_reports_a_shader_error_in_one_line(tmp_path, capsys):
    path = _bound_to(tmp_path, "vec3 luces_shade(Surface s, LightSample l) {\n  return oops;\n}\n")
    code = main(["render", str(path), "-o", str(tmp_path / "out" / "f.####.exr"), "--width", "32",
                 "--height", "32", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert f"{tmp_path / 'user.glsl'}:2" in err
    assert not list((tmp_path / "out").glob("*.exr")) if (tmp_path / "out").exists() else True


def test_inspect_lists_the_user_shaders(tmp_path, capsys):
    copy_example(tmp_path, "toon.glsl")
    path = stage(tmp_path, f"uniform asset luces:shader:surface = @toon.glsl@\n{TOON_VALUES}\n"
                           "float luces:shader:uniform:u_bands.timeSamples = {1: 3, 2: 4}")
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (entry,) = report["user_shaders"]
    assert entry["kind"] == "surface" and entry["file"] == str(tmp_path / "toon.glsl")
    assert entry["bound_at"] == "/World/Looks/M.luces:shader:surface"
    assert entry["uniforms"]["u_bands"] == {"type": "float", "from": "/World/Looks/M.luces:shader:uniform:u_bands",
                                            "animated": True}
