"""UsdPreviewSurface textures (UsdUVTexture, docs/textures.md), each through a real render of a
stage written as text, with its images written by OpenImageIO into tmp_path.

The scenes are lit by a constant DomeLight of radiance 1 alone, so a Lambertian surface of
diffuse colour k_d shows exactly k_d, and the pixels are the texture's values.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from renderer.errors import RenderError, SceneError
from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.lighting.envmap import srgb_to_linear
from renderer.scene.meshprep import build_mesh

from conftest import attr, camera, light, plane_points, prim, write_stage

LIT = (light("DomeLight", "/Dome", None, intensity=1.0), camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0)))
QUAD = [(-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0)]  # z = 0, facing +Z


def write_image(path: Path, pixels: np.ndarray, fmt=oiio.UINT8) -> Path:
    """``pixels`` (H, W, C) floats 0..1, top row first (as files store them), written by OIIO."""
    pixels = np.ascontiguousarray(pixels, dtype=np.float32)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt))
    out.write_image(pixels)
    out.close()
    return path


def quad(st=None, name: str = "uv", extra: tuple[str, ...] = ()) -> str:
    """The quad with texture coordinates ``st`` per corner (default: 0..1 over the quad)."""
    st = st or [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    lines = [attr("point3f[]", "points", QUAD), attr("int[]", "faceVertexCounts", [4]),
             attr("int[]", "faceVertexIndices", [0, 1, 2, 3]),
             attr("texCoord2f[]", f"primvars:{name}", st) + ' (\n    interpolation = "vertex"\n)',
             "rel material:binding = </Mat>", *extra]
    return prim("Mesh", "/Quad", *lines, meta='    prepend apiSchemas = ["MaterialBindingAPI"]')


def textured_material(file: str, input_: str = "diffuseColor", output: str = "rgb", *texture_lines: str,
                      varname: str = "uv", transform: dict | None = None, surface_lines: tuple[str, ...] = ()) -> str:
    """/Mat: a Lambertian UsdPreviewSurface whose ``input_`` reads texture /Mat/Tex's ``output``,
    at the primvar ``varname`` (through a UsdTransform2d when ``transform`` gives its inputs)."""
    kind = "color3f" if input_ in ("diffuseColor", "emissiveColor", "specularColor") else \
        "normal3f" if input_ == "normal" else "float"
    surface = prim("Shader", "S", 'uniform token info:id = "UsdPreviewSurface"',
                   f"{kind} inputs:{input_}.connect = </Mat/Tex.outputs:{output}>",
                   "int inputs:useSpecularWorkflow = 1", "color3f inputs:specularColor = (0, 0, 0)",
                   *surface_lines, "token outputs:surface")
    reader = prim("Shader", "Reader", 'uniform token info:id = "UsdPrimvarReader_float2"',
                  f'string inputs:varname = "{varname}"', "float2 outputs:result")
    nodes = [surface, reader]
    st_source = "</Mat/Reader.outputs:result>"
    if transform is not None:
        nodes.append(prim("Shader", "Xf", 'uniform token info:id = "UsdTransform2d"',
                          "float2 inputs:in.connect = </Mat/Reader.outputs:result>",
                          *(attr(t, f"inputs:{k}", v) for k, (t, v) in transform.items()), "float2 outputs:result"))
        st_source = "</Mat/Xf.outputs:result>"
    out_type = "float3" if output == "rgb" else "float"
    nodes.append(prim("Shader", "Tex", 'uniform token info:id = "UsdUVTexture"', f"asset inputs:file = @{file}@",
                      f"float2 inputs:st.connect = {st_source}", *texture_lines, f"{out_type} outputs:{output}"))
    return prim("Material", "/Mat", "token outputs:surface.connect = </Mat/S.outputs:surface>", *nodes)


def render_stage(path: Path, ctx, size: int = 64, **settings) -> tuple[np.ndarray, Renderer]:
    renderer = Renderer(load_usd(path), RenderSettings(width=size, height=size, half=False, **settings), ctx=ctx)
    return renderer.frame(1.0), renderer


def quad_st(renderer: Renderer) -> tuple[np.ndarray, np.ndarray]:
    """(mask of pixels well inside the quad, st = ((x + 1) / 2, (y + 1) / 2) at each pixel centre)."""
    world = plane_points(renderer, normal=(0.0, 0.0, 1.0))
    st = (world[..., :2] + 1.0) / 2.0
    inside = np.all((st > 0.02) & (st < 0.98), axis=-1)
    return inside, st


def bilinear_repeat(texels: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """GL's LINEAR filtering of ``texels`` (bottom row first) with REPEAT wrap at ``uv``."""
    h, w = texels.shape[:2]
    x, y = uv[..., 0] * w - 0.5, uv[..., 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    i0, j0 = x0.astype(int) % w, y0.astype(int) % h
    i1, j1 = (i0 + 1) % w, (j0 + 1) % h
    return ((1 - fx) * (1 - fy) * texels[j0, i0] + fx * (1 - fy) * texels[j0, i1]
            + (1 - fx) * fy * texels[j1, i0] + fx * fy * texels[j1, i1])


# -- the texels land where their UVs say -----------------------------------------------------------

def test_checkerboard_diffuse_matches_the_texels_at_each_uv_with_transform2d(tmp_path, gl_ctx):
    # a 4x4 checker of four colours (raw, so texel values are the linear colours)
    colours = np.array([[0.9, 0.1, 0.1], [0.1, 0.8, 0.2], [0.2, 0.3, 0.9], [0.7, 0.7, 0.1]])
    rows = [[colours[(i + j) % 2 + 2 * ((i // 2 + j // 2) % 2)] for i in range(4)] for j in range(4)]
    texels = np.array(rows)  # bottom row first, as GL's t = 0
    write_image(tmp_path / "checker.png", texels[::-1])
    texels = np.round(texels * 255) / 255
    # UsdTransform2d: scale, then rotate 30 degrees counter-clockwise, then translate
    transform = {"scale": ("float2", (1.5, 2.0)), "rotation": ("float", 30.0), "translation": ("float2", (0.25, 0.1))}
    stage = write_stage(tmp_path, quad(), textured_material(
        "checker.png", "diffuseColor", "rgb", 'token inputs:sourceColorSpace = "raw"',
        'token inputs:wrapS = "repeat"', 'token inputs:wrapT = "repeat"', transform=transform), *LIT)
    # trilinear alone: llvmpipe's anisotropic filter blurs magnified texels (checked loosely below)
    img, r = render_stage(stage, gl_ctx, size=96, texture_anisotropy=1.0)
    inside, st = quad_st(r)
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    scaled = st * (1.5, 2.0)
    uv = np.stack([c * scaled[..., 0] - s * scaled[..., 1] + 0.25, s * scaled[..., 0] + c * scaled[..., 1] + 0.1],
                  axis=-1)
    expected = bilinear_repeat(texels, uv)
    assert inside.sum() > 400
    err = np.abs(img[..., :3][inside] - expected[inside])
    assert np.percentile(err, 99) < 0.02 and err.mean() < 0.004, (err.max(), err.mean())
    # near each texel's centre, that texel's colour (the checker is really sampled, not averaged)
    centre = np.all(np.abs(np.mod(uv * 4.0, 1.0) - 0.5) < 0.08, axis=-1) & inside
    texel = texels[np.floor(np.mod(uv[..., 1], 1.0) * 4).astype(int), np.floor(np.mod(uv[..., 0], 1.0) * 4).astype(int)]
    assert centre.sum() > 10
    np.testing.assert_allclose(img[..., :3][centre], texel[centre], atol=0.12)
    assert len(np.unique(np.round(texel[centre], 2), axis=0)) == 4  # all four colours seen
    assert r.plan.variant.textures and "TEXTURES" in r.plan.defines
    assert not any("texture" in w.lower() for w in r.scene.warnings), r.scene.warnings
    aniso, _ = render_stage(stage, gl_ctx, size=96)  # the default: anisotropic where the GL has it
    assert np.abs(aniso[..., :3][inside] - expected[inside]).mean() < 0.05


@pytest.mark.parametrize("space", ["sRGB", "raw", "auto"])
def test_srgb_and_raw_decoding(tmp_path, gl_ctx, space):
    encoded = np.array([0.05, 0.5, 0.8])  # a constant image: filtering leaves it exact
    write_image(tmp_path / "flat.png", np.broadcast_to(encoded, (4, 4, 3)))
    stage = write_stage(tmp_path, quad(), textured_material(
        "flat.png", "diffuseColor", "rgb", f'token inputs:sourceColorSpace = "{space}"'), *LIT)
    img, r = render_stage(stage, gl_ctx, size=32)
    bytes_ = np.round(encoded * 255) / 255
    expected = bytes_ if space == "raw" else srgb_to_linear(bytes_)  # auto: an 8-bit RGB file is sRGB
    np.testing.assert_allclose(img[16, 16, :3], expected, atol=1e-3)


def test_float_texture_auto_is_raw_and_channel_outputs_pick_one_channel(tmp_path, gl_ctx):
    write_image(tmp_path / "rgba.exr", np.broadcast_to([0.3, 0.6, 0.9, 0.45], (4, 4, 4)), fmt=oiio.HALF)
    stage = write_stage(tmp_path, quad(), textured_material(
        "rgba.exr", "diffuseColor", "a", "float4 inputs:scale = (2, 2, 2, 2)", "float4 inputs:bias = (0.1, 0, 0, 0.05)"),
        *LIT)
    img, _ = render_stage(stage, gl_ctx, size=32)
    # a float file under auto is raw; the 'a' output spread over rgb: 0.45 * 2 + 0.05
    np.testing.assert_allclose(img[16, 16, :3], [0.95, 0.95, 0.95], atol=2e-3)


def test_emissive_texture_adds_light_and_occlusion_darkens_the_ambient(tmp_path, gl_ctx):
    write_image(tmp_path / "glow.png", np.broadcast_to([0.5, 0.25, 0.0], (2, 2, 3)))
    write_image(tmp_path / "ao.png", np.full((2, 2, 1), 0.4))
    glow = write_stage(tmp_path, quad(), textured_material(
        "glow.png", "emissiveColor", "rgb", 'token inputs:sourceColorSpace = "raw"',
        surface_lines=("color3f inputs:diffuseColor = (0, 0, 0)",)), *LIT, name="glow.usda")
    img, _ = render_stage(glow, gl_ctx, size=32)
    np.testing.assert_allclose(img[16, 16, :3], np.round(np.array([0.5, 0.25, 0.0]) * 255) / 255, atol=2e-3)
    ao = write_stage(tmp_path, quad(), textured_material(
        "ao.png", "occlusion", "r", 'token inputs:sourceColorSpace = "raw"',
        surface_lines=("color3f inputs:diffuseColor = (0.5, 0.5, 0.5)",)), *LIT, name="ao.usda")
    img, _ = render_stage(ao, gl_ctx, size=32)
    np.testing.assert_allclose(img[16, 16, :3], 0.5 * round(0.4 * 255) / 255, atol=2e-3)


# -- normal maps -----------------------------------------------------------------------------------

@pytest.mark.parametrize("flip_uv", [False, True])
def test_normal_map_tilts_the_shading_normal_by_its_angle(tmp_path, gl_ctx, flip_uv):
    tilt = math.radians(30.0)
    normal = np.array([math.sin(tilt), 0.0, math.cos(tilt)])  # tangent space: towards +u
    write_image(tmp_path / "normal.exr", np.broadcast_to(normal * 0.5 + 0.5, (4, 4, 3)), fmt=oiio.FLOAT)
    # flip_uv: u runs along -x, so the tangent (and the tilt) points along -x
    st = [(1.0, 0.0), (0.0, 0.0), (0.0, 1.0), (1.0, 1.0)] if flip_uv else None
    stage = write_stage(tmp_path, quad(st), textured_material(
        "normal.exr", "normal", "rgb", 'token inputs:sourceColorSpace = "raw"',
        "float4 inputs:scale = (2, 2, 2, 1)", "float4 inputs:bias = (-1, -1, -1, 0)",
        surface_lines=("color3f inputs:diffuseColor = (0.5, 0.5, 0.5)",)), *LIT)
    img, r = render_stage(stage, gl_ctx, size=32, aovs=("N",))
    n = img[16, 16, 4:7]
    expected = np.array([-normal[0] if flip_uv else normal[0], 0.0, normal[2]])
    np.testing.assert_allclose(n, expected, atol=2e-3)
    angle = math.degrees(math.acos(float(np.clip(n @ (0.0, 0.0, 1.0), -1.0, 1.0))))
    assert abs(angle - 30.0) < 0.2


def test_tangents_follow_the_uvs_and_their_handedness():
    mesh, _ = build_mesh("/Quad", np.array(QUAD), np.array([4]), np.array([0, 1, 2, 3]),
                         uvs=np.array([(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)]))  # u along +y, v along +x
    np.testing.assert_allclose(mesh.tangents[:, :3], np.broadcast_to([0.0, 1.0, 0.0], (len(mesh.points), 3)),
                               atol=1e-9)
    # bitangent = w cross(n, t) = w cross(+z, +y) = -w x must point along +v = +x: w = -1 (mirrored UVs)
    assert np.all(mesh.tangents[:, 3] == -1.0)


# -- UDIM and usdz ---------------------------------------------------------------------------------

def test_udim_pair_each_tile_on_its_half(tmp_path, gl_ctx):
    write_image(tmp_path / "paint.1001.png", np.broadcast_to([0.8, 0.1, 0.1], (8, 8, 3)))
    write_image(tmp_path / "paint.1002.png", np.broadcast_to([0.1, 0.2, 0.9], (16, 16, 3)))  # sizes may differ
    st = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]  # u 0..2: tile 1001 on the left, 1002 on the right
    stage = write_stage(tmp_path, quad(st), textured_material(
        "paint.<UDIM>.png", "diffuseColor", "rgb", 'token inputs:sourceColorSpace = "raw"'), *LIT)
    img, r = render_stage(stage, gl_ctx, size=64)
    inside, st_px = quad_st(r)
    left = inside & (st_px[..., 0] < 0.45)
    right = inside & (st_px[..., 0] > 0.55)
    np.testing.assert_allclose(img[..., :3][left], np.broadcast_to(np.round([204, 25.5, 25.5]) / 255,
                                                                   (left.sum(), 3)), atol=3e-3)
    np.testing.assert_allclose(img[..., :3][right], np.broadcast_to(np.round([25.5, 51, 229.5]) / 255,
                                                                    (right.sum(), 3)), atol=3e-3)
    image = r.scene.materials[r.scene.instances[0].material].textures["diffuse_color"].image
    assert image.udim_grid == (2, 1) and [t for t, _ in image.tiles] == [1001, 1002]


def test_texture_inside_a_usdz_package(tmp_path, gl_ctx):
    from pxr import UsdUtils

    folder = tmp_path / "asset"
    folder.mkdir()
    write_image(folder / "wood.png", np.broadcast_to([0.6, 0.4, 0.2], (4, 4, 3)))
    stage = write_stage(folder, quad(), textured_material(
        "wood.png", "diffuseColor", "rgb", 'token inputs:sourceColorSpace = "raw"'), *LIT)
    package = tmp_path / "asset.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(stage), str(package))
    (folder / "wood.png").unlink()  # only the package's copy is left
    img, r = render_stage(package, gl_ctx, size=32)
    np.testing.assert_allclose(img[16, 16, :3], np.round(np.array([0.6, 0.4, 0.2]) * 255) / 255, atol=2e-3)
    assert not any("texture" in w.lower() for w in r.scene.warnings), r.scene.warnings


# -- what a scene without textures compiles ----------------------------------------------------------

def test_a_scene_without_textures_compiles_no_texture_code(tmp_path, gl_ctx):
    from conftest import material, mesh

    stage = write_stage(tmp_path, material(), mesh("/Quad", QUAD, [4], [0, 1, 2, 3]), *LIT)
    img, r = render_stage(stage, gl_ctx, size=16)
    assert not r.plan.variant.textures and "TEXTURES" not in r.plan.defines
    assert "texture code, texture coordinates and tangents: no material reads a texture" in r.plan.left_out
    assert r.plan.memory["textures"] == 0
    assert "u_tex_mode" not in r.program and r.main_pass.textures.resident_bytes == 0
    np.testing.assert_allclose(img[8, 8, :3], 0.5, atol=2e-3)


# -- bad input ---------------------------------------------------------------------------------------

FALLBACK = "float4 inputs:fallback = (0.1, 0.6, 0.3, 1)"


def test_missing_texture_warns_and_draws_the_fallback_strict_refuses(tmp_path, gl_ctx):
    stage = write_stage(tmp_path, quad(), textured_material("nowhere.png", "diffuseColor", "rgb", FALLBACK), *LIT)
    img, r = render_stage(stage, gl_ctx, size=32)
    np.testing.assert_allclose(img[16, 16, :3], [0.1, 0.6, 0.3], atol=2e-3)
    [warning] = [w for w in r.scene.warnings if "nowhere.png" in w]
    assert "/Mat/Tex" in warning and "inputs:diffuseColor" in warning and "not found" in warning
    assert "fallback" in warning
    assert not r.plan.variant.textures  # nothing left to sample
    with pytest.raises(SceneError) as err:
        load_usd(stage, strict=True)
    assert err.value.where == "/Mat/Tex" and "nowhere.png" in str(err.value) and "diffuseColor" in str(err.value)


def test_missing_texture_without_fallback_keeps_the_input_value(tmp_path, gl_ctx):
    stage = write_stage(tmp_path, quad(), textured_material(
        "nowhere.png", "diffuseColor", "rgb", surface_lines=("color3f inputs:diffuseColor = (0.25, 0.5, 0.75)",)),
        *LIT)
    img, r = render_stage(stage, gl_ctx, size=32)
    np.testing.assert_allclose(img[16, 16, :3], [0.25, 0.5, 0.75], atol=2e-3)
    assert any("nowhere.png" in w and "input's value" in w for w in r.scene.warnings)


def test_corrupt_texture_warns_and_draws_the_fallback(tmp_path, gl_ctx):
    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 20)
    stage = write_stage(tmp_path, quad(), textured_material("broken.png", "diffuseColor", "rgb", FALLBACK), *LIT)
    img, r = render_stage(stage, gl_ctx, size=32)
    np.testing.assert_allclose(img[16, 16, :3], [0.1, 0.6, 0.3], atol=2e-3)
    [warning] = [w for w in r.scene.warnings if "broken.png" in w]
    assert "cannot be read" in warning and "/Mat/Tex" in warning


def test_truncated_texture_is_a_located_render_error(tmp_path, gl_ctx):
    write_image(tmp_path / "full.exr", np.random.default_rng(1).random((64, 64, 3)), fmt=oiio.FLOAT)
    data = (tmp_path / "full.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) // 2])  # the header reads, the pixels do not
    stage = write_stage(tmp_path, quad(), textured_material("cut.exr", "diffuseColor", "rgb", FALLBACK), *LIT)
    scene = load_usd(stage)
    if any("cut.exr" in w for w in scene.warnings):  # this OIIO reads the damage in the header already
        return
    with pytest.raises(RenderError) as err:
        Renderer(scene, RenderSettings(width=16, height=16), ctx=gl_ctx).frame(1.0)
    assert "/Mat/Tex" in str(err.value) and "cut.exr" in str(err.value)


def test_texture_over_the_budget_is_downsampled_with_a_warning(tmp_path, gl_ctx):
    write_image(tmp_path / "huge.png", np.broadcast_to([0.2, 0.4, 0.6], (1024, 1024, 3)))
    stage = write_stage(tmp_path, quad(), textured_material(
        "huge.png", "diffuseColor", "rgb", 'token inputs:sourceColorSpace = "raw"'), *LIT)
    img, r = render_stage(stage, gl_ctx, size=32, texture_budget_mib=1)
    [warning] = [w for w in r.plan.warnings if "huge.png" in w]
    assert "downsampled from 1024x1024 to 256x256" in warning and "1 MiB texture budget" in warning
    assert r.plan.memory["textures"] <= 1 << 20
    assert r.main_pass.textures.resident_bytes == r.plan.memory["textures"]
    np.testing.assert_allclose(img[16, 16, :3], np.round(np.array([0.2, 0.4, 0.6]) * 255) / 255, atol=2e-3)


def test_same_content_under_two_names_is_one_texture(tmp_path, gl_ctx):
    write_image(tmp_path / "a.png", np.broadcast_to([0.2, 0.4, 0.6], (8, 8, 3)))
    (tmp_path / "b.png").write_bytes((tmp_path / "a.png").read_bytes())
    mat_a = textured_material("a.png", "diffuseColor", "rgb")
    mat_b = textured_material("b.png", "diffuseColor", "rgb").replace("/Mat", "/MatB").replace('"Mat"', '"MatB"')
    second = quad().replace('"Quad"', '"Quad2"').replace("</Mat>", "</MatB>")
    stage = write_stage(tmp_path, quad(), second, mat_a, mat_b, *LIT)
    img, r = render_stage(stage, gl_ctx, size=16)
    assert r.plan.memory["textures"] == (8 * 8 * 8 * 4) // 3  # one image: sRGB (auto), as half floats
    assert r.main_pass.textures.resident_bytes == r.plan.memory["textures"]


@pytest.mark.parametrize("mode, at_1_25, at_minus_0_75", [
    ("repeat", "A", "A"), ("mirror", "B", "B"), ("clamp", "B", "A"), ("black", None, None)])
def test_wrap_modes_outside_the_unit_square(tmp_path, gl_ctx, mode, at_1_25, at_minus_0_75):
    a, b = np.array([0.8, 0.2, 0.1]), np.array([0.1, 0.3, 0.9])
    write_image(tmp_path / "ab.png", np.array([[a, a, b, b]]))  # one row: A on the left half, B on the right
    st = [(-1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (-1.0, 1.0)]  # u from -1 to 2 across the quad
    stage = write_stage(tmp_path, quad(st), textured_material(
        "ab.png", "diffuseColor", "rgb", 'token inputs:sourceColorSpace = "raw"', f'token inputs:wrapS = "{mode}"',
        'token inputs:wrapT = "clamp"'), *LIT)
    img, r = render_stage(stage, gl_ctx, size=96, texture_anisotropy=1.0)
    inside, st_px = quad_st(r)
    u = -1.0 + 3.0 * st_px[..., 0]
    colour = {"A": np.floor(a * 255 + 0.5) / 255, "B": np.floor(b * 255 + 0.5) / 255, None: np.zeros(3)}  # as OIIO rounds
    for where, expected in ((1.25, at_1_25), (-0.75, at_minus_0_75)):
        near = inside & (np.abs(u - where) < 0.08)
        assert near.sum() > 5
        np.testing.assert_allclose(img[..., :3][near], np.broadcast_to(colour[expected], (near.sum(), 3)), atol=3e-3)
