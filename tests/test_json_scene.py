"""JSON scenes and jobs: the example scenes load and render, every Scene field is reachable from
JSON with the model's defaults, transforms/keyframes/units follow closed forms and USD, JSON and
its USD conversion are the same Scene and render the same EXRs, jobs apply their changes."""
from __future__ import annotations

import dataclasses
import inspect
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Usd, UsdGeom

import renderer
from renderer.cli import main
from renderer.lighting.environment import pole_rotation
from renderer.io.json_scene import compose_trs, load_job, load_json, schemas
from renderer.io.usd import load_usd
from renderer.io.usd_write import write_usd
from renderer.scene import (Camera, DomeSettings, Instance, Light, Material, Scene, ShadowSettings, Track,
                            shapes)
from renderer.scene.camera import look_at
from renderer.scene.radiometry import axis_scales
from renderer.scene.frame import scene_light

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "scenes").glob("*.json"))
SCHEMA = schemas()["scene"]
DEFS = SCHEMA["$defs"]

# Every feature of the format at once (Z up, centimetres, step keys, every shape and light kind).
FULL = {
    "version": 1, "start": 1, "end": 6, "fps": 30, "up_axis": "Z", "meters_per_unit": 0.01,
    "specular_model": "phong", "ambient": [0.01, 0.02, 0.03],
    "materials": [{"name": "m", "diffuse_color": {"keyframes": [{"time": 1, "value": [0.9, 0.2, 0.1]},
                                                                {"time": 6, "value": [0.1, 0.2, 0.9]}]},
                   "specular_color": [0.3, 0.3, 0.3], "use_specular_workflow": True, "metallic": 0.2,
                   "roughness": {"keyframes": [{"time": 1, "value": 0.3}, {"time": 3, "value": 0.7}],
                                 "interpolation": "step"},
                   "emissive_color": [0.01, 0, 0], "opacity": 0.5},
                  {"name": "default", "diffuse_color": [0.6, 0.6, 0.6]}],
    "meshes": [{"name": "s", "shape": "sphere", "radius": 50}, {"name": "c", "shape": "cube", "size": 30},
               {"name": "cy", "shape": "cylinder", "radius": 20, "height": 60, "axis": "X"},
               {"name": "co", "shape": "cone", "radius": 20, "height": 40, "axis": "Y"},
               {"name": "ca", "shape": "capsule", "radius": 15, "height": 30},
               {"name": "p", "shape": "plane", "width": 800, "length": 800},
               {"name": "quad", "points": [[0, 0, 0], [100, 0, 0], [0, 100, 0], [100, 100, 0]],
                "triangles": [[0, 1, 2], [1, 3, 2]], "normals": [[0, 0, 1]] * 4}],
    "instances": [
        {"name": "s", "mesh": "s", "material": "m", "double_sided": True, "cast_shadows": False,
         "transform": {"translate": [0, 0, 60], "scale": [1, 1.5, 1],
                       "rotate": {"keyframes": [{"time": 1, "value": [0, 0, 0]}, {"time": 6, "value": [0, 0, 180]}]}},
         "visible": {"keyframes": [{"time": 1, "value": True}, {"time": 5, "value": False}]}},
        {"name": "c", "mesh": "c", "transform": {"matrix": [[1, 0, 0, 150], [0, 1, 0, 0], [0, 0, 1, 15], [0, 0, 0, 1]]}},
        {"name": "cy", "mesh": "cy", "transform": {"translate": [-150, 0, 20]}},
        {"name": "co", "mesh": "co", "transform": {"translate": [0, 150, 20]}},
        {"name": "ca", "mesh": "ca", "transform": {"translate": [0, -150, 30]}},
        {"name": "p", "mesh": "p"},
        {"name": "quad", "mesh": "quad", "transform": {"translate": [150, 150, 1]}}],
    "lights": [
        {"name": "sun", "kind": "distant", "angle": 2, "intensity": 3, "exposure": 0.5, "color": [1, 0.9, 0.8],
         "enable_color_temperature": True, "color_temperature": 5000, "normalize": True, "diffuse": 0.9,
         "specular": 0.8, "transform": {"rotate": [-60, 20, 0]},
         "shadow": {"enable": {"keyframes": [{"time": 1, "value": True}, {"time": 3, "value": False}]},
                    "color": [0.1, 0, 0], "distance": 5000, "falloff": 1000, "falloff_gamma": 2, "resolution": 512,
                    "bias": 0.7, "normal_offset": 2, "filter": "pcss", "kernel": 3},
         "shadow_link": {"excludes": ["c"]}},
        {"name": "spot", "kind": "sphere", "radius": 10, "treat_as_point": True, "intensity": 5000, "normalize": True,
         "cone_angle": 40, "cone_softness": 0.3, "focus": 2,
         "visible": {"keyframes": [{"time": 1, "value": False}, {"time": 2, "value": True}]},
         "transform": {"look_at": {"eye": {"keyframes": [{"time": 1, "value": [300, 0, 300]},
                                                         {"time": 6, "value": [-300, 0, 300]}]},
                                   "target": [0, 0, 0], "up": [0, 0, 1]}}},
        {"name": "panel", "kind": "rect", "width": 50, "height": 20, "transform": {"translate": [0, 0, 400]},
         "intensity": {"keyframes": [{"time": 1, "value": 1}, {"time": 6, "value": 10}], "interpolation": "hold"}},
        {"name": "disk", "kind": "disk", "radius": 15, "intensity": 20, "transform": {"translate": [0, 200, 400]},
         "shadow_link": {"include_root": False, "includes": ["s", "/World/Geometry/quad"]}},
        {"name": "sky", "kind": "dome", "intensity": 0.5, "dome": {"preset": "grace_cathedral", "pole_axis": "Z"}}],
    "cameras": [{"name": "cam", "focal_length": {"keyframes": [{"time": 1, "value": 35}, {"time": 6, "value": 50}]},
                 "horizontal_aperture": 36, "vertical_aperture": 24, "near": 1, "far": 10000,
                 "transform": {"look_at": {"eye": [600, -600, 400], "target": [0, 0, 0], "up": [0, 0, 1]}}}],
    "render": {"resolution": [64, 48], "camera": "cam", "frames": "1:6x2", "output": "out/f.####.exr",
               "format": "float", "aovs": ["Z", "N", "shadow.sun"], "samples": 2, "shadow_resolution": 256},
}


def write_json(folder: Path, doc: dict, name: str = "scene.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(doc, indent=2))
    return path


def read_exr(path: Path) -> np.ndarray:
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return buf.get_pixels(oiio.FLOAT)


# -- example scenes --------------------------------------------------------------------------

@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_scenes_validate_and_render(path: Path, gl_ctx) -> None:
    from renderer.frame_loop import Renderer, RenderSettings

    assert main(["validate", str(path)]) == 0
    scene = renderer.load(path)
    image = Renderer(scene, RenderSettings(width=48, height=32), ctx=gl_ctx).frame(scene.start)
    assert image.shape == (32, 48, 4) and np.all(np.isfinite(image))
    assert 0.05 < float(image[..., :3].mean()) < 5.0


def test_lambert_plane_is_albedo_over_pi_times_irradiance(tmp_path: Path) -> None:
    """E = intensity (angle 0), rho = 0.5, straight down: every pixel is rho/pi * E = 0.5."""
    scene, settings = load_json(ROOT / "scenes" / "lambert_plane.json")
    (E,) = {float(e) for e in scene_light(0, scene.lights[0], 1.0).emission.rgb}
    assert E == pytest.approx(math.pi, rel=1e-7)  # pi at float32 precision
    w, h = settings["resolution"]
    renderer.render(scene, frames=[1], output=str(tmp_path / "lambert.####.exr"), width=w, height=h,
                    half=settings["format"] == "half")
    image = read_exr(tmp_path / "lambert.0001.exr")
    np.testing.assert_allclose(image[..., :3], 0.5 / math.pi * E, rtol=1e-6)
    np.testing.assert_array_equal(image[..., 3], 1.0)


# -- the format covers the model -------------------------------------------------------------

# Model fields with no JSON property of the same name, and why.
NOT_PROPERTIES = {
    "path": "from 'name' (/World/Geometry|Lights|Cameras/<name>)", "kind": "the light branch's 'kind'",
    "mesh": "a mesh name", "material": "a material name", "transform": "the transform object",
    "source": "the file", "meshes": "list", "materials": "list", "instances": "list", "lights": "list",
    "cameras": "list", "warnings": "loader output", "environment_stats": "renderer output",
    "radiance_sh": "computed by renderer/lighting/environment.py", "stage_up": "the file's up_axis",
    "extracted_from": "set by renderer/lighting/environment.py for suns cut out of a dome",
    "render_defaults": "render.samples (as a stage's luces:supersample)",
    "part_materials": "GeomSubset material bindings (USD only)",
    "job_files": "the render jobs that changed the scene (load_job)",
    "instance_groups": "PointInstancer groups drawn instanced (USD only)", "framing": "the loader's framing camera",
    "textures": "UsdUVTexture networks (USD only, docs/textures.md)",
    "emitted_by": "a MeshLightAPI gprim's material (USD only, docs/radiometry.md)",
}


@pytest.mark.parametrize("cls, objects", [
    (Material, [DEFS["material"]]), (Instance, [DEFS["instance"]]), (Camera, [DEFS["camera"]]),
    (ShadowSettings, [DEFS["shadow"]]), (DomeSettings, [DEFS["dome"]]), (Light, DEFS["light"]["anyOf"]),
    (Scene, [SCHEMA]),
], ids=lambda x: x.__name__ if isinstance(x, type) else "")
def test_every_model_field_is_a_property_with_the_models_default(cls: type, objects: list[dict]) -> None:
    """Light: every kind's branch that has the property. Required properties have no default."""
    for f in dataclasses.fields(cls):
        if f.name in NOT_PROPERTIES:
            continue
        owners = [o for o in objects if f.name in o["properties"]]
        assert owners, f"{cls.__name__}.{f.name} cannot be set from JSON"
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(default) or isinstance(default, dict):
            continue  # an object (shadow, shaders): its own fields are checked on their own
        for owner in owners:
            prop = owner["properties"][f.name]
            if default is None or default is dataclasses.MISSING or f.name in owner.get("required", []):
                assert "default" not in prop, f"{cls.__name__}.{f.name}"
                continue
            expected = default.values[0] if isinstance(default, Track) else default
            assert np.array_equal(np.asarray(prop["default"]), np.asarray(expected)), \
                f"{cls.__name__}.{f.name}: schema default {prop['default']} != model default {expected}"


@pytest.mark.parametrize("shape", ["sphere", "cube", "cylinder", "cone", "capsule", "plane"])
def test_shape_defaults_are_the_usd_ones_in_shapes_py(shape: str) -> None:
    branch = next(b for b in DEFS["mesh"]["anyOf"] if b["properties"].get("shape", {}).get("const") == shape)
    signature = inspect.signature(getattr(shapes, shape))
    params = {k: v for k, v in branch["properties"].items() if k not in ("name", "shape")}
    assert params
    for name, prop in params.items():
        assert prop["default"] == signature.parameters[name].default, f"{shape}.{name}"


# -- transforms, keyframes, units ----------------------------------------------------------------

def test_translate_rotate_scale_compose_like_usd_xform_ops() -> None:
    rng = np.random.default_rng(7)
    stage = Usd.Stage.CreateInMemory()
    xf = UsdGeom.Xform.Define(stage, "/X")
    ops = xf.AddTranslateOp(), xf.AddRotateXYZOp(), xf.AddScaleOp()
    for _ in range(20):
        t, r, s = rng.uniform(-5, 5, 3), rng.uniform(-180, 180, 3), rng.uniform(0.2, 3, 3)
        for op, v in zip(ops, (t, r, s)):
            op.Set(Gf.Vec3d(*v) if op is ops[0] else Gf.Vec3f(*v))
        usd = np.array(xf.GetLocalTransformation(), dtype=np.float64).T
        r32, s32 = np.float32(r).astype(np.float64), np.float32(s).astype(np.float64)
        np.testing.assert_allclose(compose_trs(t, r32, s32), usd, atol=1e-12)


def test_look_at_aims_minus_z_and_matrix_is_taken_as_written(tmp_path: Path) -> None:
    doc = {"version": 1, "meshes": [{"name": "b", "shape": "cube"}],
           "instances": [{"name": "b", "mesh": "b", "transform": {"matrix": [[2, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3],
                                                                            [0, 0, 0, 1]]}}],
           "lights": [{"name": "l", "kind": "sphere", "transform": {"look_at": {"eye": [1, 5, 2], "target": [1, 0, 2],
                                                                            "up": [0, 0, -1]}}}],
           "cameras": [{"name": "c", "transform": {"look_at": {"eye": [3, 4, 5], "target": [0, 1, 0]}}}]}
    scene, _ = load_json(write_json(tmp_path, doc))
    np.testing.assert_array_equal(scene.instances[0].transform.at(1)[:3, 3], [1, 2, 3])
    np.testing.assert_array_equal(scene.instances[0].transform.at(1) @ [1, 0, 0, 1], [3, 2, 3, 1])
    light = scene.lights[0].transform.at(1)
    np.testing.assert_allclose(light[:3, :3] @ [0, 0, -1], [0, -1, 0], atol=1e-15)
    np.testing.assert_array_equal(scene.cameras[0].transform.at(1), look_at([3, 4, 5], [0, 1, 0]))


def test_keyframes_linear_step_hold_and_outside_the_keys(tmp_path: Path) -> None:
    keys = [{"time": 2, "value": 0}, {"time": 6, "value": 8}]
    doc = {"version": 1, "start": 1, "end": 8, "meshes": [{"name": "b", "shape": "cube"}],
           "instances": [{"name": "b", "mesh": "b", "visible": {"keyframes": [{"time": 1, "value": True},
                                                                             {"time": 4, "value": False}]}}],
           "lights": [{"name": n, "kind": "sphere", "intensity": {"keyframes": keys, "interpolation": n}}
                      for n in ("linear", "step", "hold")],
           "cameras": [{"name": "c"}]}
    scene, _ = load_json(write_json(tmp_path, doc))
    linear, step, hold = (light.intensity for light in scene.lights)
    assert [linear.at(t) for t in (1, 2, 3, 5.5, 6, 8)] == [0, 0, 2, 7, 8, 8]
    for held in (step, hold):
        assert [held.at(t) for t in (1, 2, 5.999, 6, 8)] == [0, 0, 0, 8, 8]
    visible = scene.instances[0].visible
    assert [visible.at(t) for t in (1, 3.9, 4, 8)] == [True, True, False, False]


def test_animated_transforms_are_sampled_every_frame_like_the_usd_loader(tmp_path: Path) -> None:
    doc = {"version": 1, "start": 1, "end": 5, "meshes": [{"name": "b", "shape": "cube"}],
           "instances": [{"name": "b", "mesh": "b", "transform": {
               "translate": [1, 0, 0], "rotate": {"keyframes": [{"time": 1, "value": [0, 0, 0]},
                                                              {"time": 5, "value": [0, 180, 0]}]}}}],
           "cameras": [{"name": "c"}]}
    track = load_json(write_json(tmp_path, doc))[0].instances[0].transform
    np.testing.assert_array_equal(track.times, [1, 2, 3, 4, 5])
    for frame in range(1, 6):  # exact at frames: the angle is interpolated, then composed
        np.testing.assert_allclose(track.at(frame), compose_trs([1, 0, 0], [0, 45 * (frame - 1), 0], [1, 1, 1]),
                                   atol=1e-15)


def test_z_up_centimetres_become_y_up_metres(tmp_path: Path) -> None:
    doc = {"version": 1, "up_axis": "Z", "meters_per_unit": 0.01,
           "meshes": [{"name": "ball", "shape": "sphere", "radius": 50}],
           "instances": [{"name": "ball", "mesh": "ball", "transform": {"translate": [0, 0, 100]}}],
           "lights": [{"name": "lamp", "kind": "sphere", "radius": 50, "transform": {"translate": [100, 200, 300]},
                       "shadow": {"distance": 500, "falloff": -1}}],
           "cameras": [{"name": "c", "near": 10, "far": 5000}]}
    scene, _ = load_json(write_json(tmp_path, doc))
    m = scene.instances[0].transform.at(1)
    world = scene.meshes[0].points @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_allclose(world.mean(axis=0), [0, 1, 0], atol=1e-12)  # Z up 1 m is Y up 1 m
    np.testing.assert_allclose(np.linalg.norm(world - [0, 1, 0], axis=1), 0.5, rtol=1e-12)
    light = scene.lights[0]
    np.testing.assert_allclose(light.transform.at(1)[:3, 3], [1, 3, -2], atol=1e-15)
    np.testing.assert_allclose(axis_scales(light.transform.at(1)), 1.0, atol=1e-15)  # sizes scale once
    assert light.radius.at(1) == pytest.approx(0.5, rel=1e-7)
    assert (light.shadow.distance.at(1), light.shadow.falloff.at(1)) == (pytest.approx(5.0), -1.0)
    assert (scene.cameras[0].near, scene.cameras[0].far) == (pytest.approx(0.1), pytest.approx(50.0))
    assert scene.up_axis == "Z"


# -- shapes ----------------------------------------------------------------------------------

def _volume_and_winding(mesh) -> tuple[float, bool]:
    p, n, t = mesh.points, mesh.normals, mesh.triangles
    g = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    outward = np.einsum("ij,ij->i", g, n[t].sum(axis=1)) > 0
    return float(np.einsum("ij,ij->i", p[t[:, 0]], g).sum() / 6.0), bool(outward.all())


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_shapes_are_closed_outward_and_exact(axis: str) -> None:
    k = "XYZ".index(axis)
    n = 64
    polygon = n / 2 * math.sin(2 * math.pi / n)  # area of the inscribed n-gon of radius 1
    for mesh, volume, half_length in [
        (shapes.cylinder(0.5, 3.0, axis), polygon * 0.25 * 3.0, 1.5),
        (shapes.cone(0.5, 3.0, axis), polygon * 0.25 * 3.0 / 3.0, 1.5),
        (shapes.capsule(0.5, 1.0, axis), None, 1.0),
    ]:
        v, outward = _volume_and_winding(mesh)
        assert outward, mesh.name
        np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-15)
        assert mesh.points[:, k].min() == pytest.approx(-half_length) and mesh.points[:, k].max() == pytest.approx(half_length)
        if volume is not None:
            assert v == pytest.approx(volume, rel=1e-12)
    capsule = shapes.capsule(0.5, 1.0, axis)  # every point at distance r from the axis segment
    along = np.clip(capsule.points[:, k], -0.5, 0.5)
    core = np.zeros_like(capsule.points)
    core[:, k] = along
    np.testing.assert_allclose(np.linalg.norm(capsule.points - core, axis=1), 0.5, rtol=1e-12)
    plane = shapes.plane(2.0, 3.0, axis)
    np.testing.assert_array_equal(plane.normals, np.tile(np.eye(3)[k], (4, 1)))
    width_axis, length_axis = (2 if axis == "X" else 0), (2 if axis == "Y" else 1)  # USD's Plane rule
    assert np.ptp(plane.points[:, width_axis]) == 2.0 and np.ptp(plane.points[:, length_axis]) == 3.0
    assert _volume_and_winding(plane)[1]


def test_sphere_and_cube_closed_forms() -> None:
    ball = shapes.sphere(2.0)
    np.testing.assert_allclose(np.linalg.norm(ball.points, axis=1), 2.0, rtol=1e-15)
    np.testing.assert_allclose(ball.normals, ball.points / 2.0, atol=1e-15)
    assert _volume_and_winding(ball)[1]
    assert len(ball.points) == 2 + 31 * 64 and len(ball.triangles) == 2 * 64 * 31
    box = shapes.cube(3.0)
    v, outward = _volume_and_winding(box)
    assert outward and v == pytest.approx(27.0, rel=1e-15) and np.abs(box.points).max() == 1.5


# -- JSON and USD are the same scene ------------------------------------------------------------

def _inputs_at(obj, t: float) -> dict:
    """Every authored input of a Scene object at ``t`` (nested settings too), as plain values to compare."""
    values = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        values[f.name] = value.at(t) if isinstance(value, Track) else \
            _inputs_at(value, t) if dataclasses.is_dataclass(value) else value
    return values


def _assert_same(a, b, where: str, exact: bool = True) -> None:
    if isinstance(a, dict):
        for key in a:
            if key not in ("radiance_sh", "pole_axis", "stage_up", "mesh", "material"):  # see assert_same_scene
                _assert_same(a[key], b[key], f"{where}.{key}", exact)
    elif a is None or isinstance(a, (str, tuple)):
        assert a == b, where
    elif exact:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=where)
    else:
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-6, err_msg=where)


def assert_same_scene(a: Scene, b: Scene) -> None:
    """Same values at every frame and between frames; meshes to float32 precision (USD's points)."""
    assert (a.start, a.end, a.fps, a.specular_model) == (b.start, b.end, b.fps, b.specular_model)
    assert a.render_defaults == b.render_defaults
    assert len(a.instances) == len(b.instances) and len(a.lights) == len(b.lights)
    for ia, ib in zip(a.instances, b.instances):
        ma, mb = a.meshes[ia.mesh], b.meshes[ib.mesh]
        np.testing.assert_array_equal(ma.triangles, mb.triangles)
        _assert_same(ma.points, mb.points, ia.path, exact=False)
        _assert_same(ma.normals, mb.normals, ia.path, exact=False)
    for t in np.arange(a.start, a.end + 0.5, 0.5):
        _assert_same(a.ambient.at(t), b.ambient.at(t), f"t={t} ambient")
        for group in ("instances", "lights", "cameras"):
            for i, (x, y) in enumerate(zip(getattr(a, group), getattr(b, group))):
                _assert_same(_inputs_at(x, t), _inputs_at(y, t), f"t={t} {group}[{i}]")
        for x, y in zip(a.instances, b.instances):  # material indices differ; their contents do not
            _assert_same(_inputs_at(a.materials[x.material], t), _inputs_at(b.materials[y.material], t),
                         f"t={t} material of {x.path}")
    for la, lb in zip(a.lights, b.lights):  # the written stage is Y up: the pole axis is restated
        if la.dome is not None:
            np.testing.assert_array_equal(pole_rotation(la.dome.pole_axis, la.dome.stage_up),
                                          pole_rotation(lb.dome.pole_axis, lb.dome.stage_up))


def test_json_and_its_usd_conversion_are_the_same_scene(tmp_path: Path) -> None:
    scene, _ = load_json(write_json(tmp_path, FULL))
    assert write_usd(scene, tmp_path / "full.usda") == []
    assert_same_scene(scene, load_usd(tmp_path / "full.usda"))


def test_converted_stage_says_everything_in_usd_terms(tmp_path: Path) -> None:
    scene, _ = load_json(write_json(tmp_path, FULL))
    assert main(["convert", str(tmp_path / "scene.json"), str(tmp_path / "full.usda")]) == 0
    stage = Usd.Stage.Open(str(tmp_path / "full.usda"))
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (1, 6, 30)
    spot = stage.GetPrimAtPath("/World/Lights/spot")
    assert spot.GetTypeName() == "SphereLight" and spot.HasAPI("ShapingAPI") and spot.HasAPI("ShadowAPI")
    assert spot.GetAttribute("inputs:shaping:cone:angle").Get() == 40
    sun = stage.GetPrimAtPath("/World/Lights/sun")
    assert sun.GetAttribute("inputs:shadow:enable").GetTimeSamples() == [1, 3]
    assert {n: sun.GetAttribute(f"luces:shadow:{n}").Get() for n in ("resolution", "filter", "kernel")} == \
        {"resolution": 512, "filter": "pcss", "kernel": 3}
    ball = stage.GetPrimAtPath("/World/Geometry/s")
    assert ball.GetAttribute("primvars:luces:castShadows").Get() is False
    assert str(ball.GetRelationship("material:binding").GetTargets()[0]) == "/World/Materials/m"
    held = stage.GetPrimAtPath("/World/Materials/m/PreviewSurface").GetAttribute("inputs:roughness")
    assert held.Get(2.999) == pytest.approx(0.3) and held.Get(3) == pytest.approx(0.7)


def test_json_and_usd_render_the_same_exrs(tmp_path: Path) -> None:
    source = ROOT / "scenes" / "courtyard_small.json"
    assert main(["convert", str(source), str(tmp_path / "courtyard_small.usda")]) == 0
    for name, path in (("json", source), ("usd", tmp_path / "courtyard_small.usda")):
        renderer.render(renderer.load(path), frames=[1, 13, 24], output=str(tmp_path / f"{name}.####.exr"),
                        width=64, height=36, half=False)
    for frame in (1, 13, 24):
        a, b = (read_exr(tmp_path / f"{n}.{frame:04d}.exr") for n in ("json", "usd"))
        assert a.shape == (36, 64, 4) and float(a[..., :3].mean()) > 0.05
        assert float(np.abs(a - b).max()) <= 1e-5


def test_every_feature_renders_the_same_from_json_and_usd(tmp_path: Path, gl_ctx) -> None:
    from renderer.frame_loop import Renderer, RenderSettings

    write_json(tmp_path, FULL)
    write_usd(load_json(tmp_path / "scene.json")[0], tmp_path / "full.usda")
    images = []
    for path in (tmp_path / "scene.json", tmp_path / "full.usda"):
        r = Renderer(renderer.load(path), RenderSettings(width=48, height=36), ctx=gl_ctx)
        images.append([r.frame(t) for t in (1.0, 2.5, 6.0)])
    for a, b in zip(*images):
        assert float(a[..., :3].mean()) > 0.01
        assert float(np.abs(a - b).max()) <= 1e-5


# -- render settings, jobs, references ------------------------------------------------------------

def test_render_settings_resolve_against_the_file(tmp_path: Path) -> None:
    scene, settings = load_json(write_json(tmp_path, FULL))
    assert settings == {"resolution": (64, 48), "camera": "/World/Cameras/cam", "frames": [1.0, 3.0, 5.0],
                        "output": str(tmp_path / "out" / "f.####.exr"), "format": "float",
                        "aovs": ["Z", "N", "shadow.sun"], "samples": 2, "shadow_resolution": 256,
                        "default_light": "camera", "shader_paths": None, "shaders": None, "msaa": None,
                        "msaa_filter": None}
    assert scene.cameras[0].path == settings["camera"]


def test_job_changes_lights_and_render_settings_of_a_json_scene(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    write_json(tmp_path / "scenes", FULL)
    job = {"version": 1, "scene": "scenes/scene.json",
           "render": {"resolution": [32, 16], "frames": "2,4", "output": "renders/job.####.exr"},
           "lights": {"panel": {"enable": False}, "sun": {"intensity": 7, "shadow": {"resolution": 2048}},
                      "/World/Lights/spot": {"cone_angle": {"keyframes": [{"time": 1, "value": 10},
                                                                          {"time": 6, "value": 60}]}}}}
    scene, settings = load_job(write_json(tmp_path, job, "job.json"))
    assert [light.path.rsplit("/", 1)[1] for light in scene.lights] == ["sun", "spot", "disk", "sky"]
    sun, spot = scene.lights[0], scene.lights[1]
    assert sun.intensity.at(1) == 7 and sun.shadow.resolution == 2048
    assert sun.shadow.filter == "pcss" and sun.shadow.bias == 0.7  # untouched settings stay
    assert spot.cone_angle.at(3.5) == 35
    assert settings["resolution"] == (32, 16) and settings["frames"] == [2.0, 4.0]
    assert settings["output"] == str(tmp_path / "renders" / "job.####.exr")
    assert settings["samples"] == 2  # from the scene's own render settings


def test_job_drives_a_usd_stage_by_prim_name_or_path(tmp_path: Path) -> None:
    write_usd(load_json(ROOT / "scenes" / "courtyard_small.json")[0], tmp_path / "yard.usda")
    job = {"version": 1, "scene": "yard.usda", "render": {"camera": "/World/Cameras/main"},
           "lights": {"lamp": {"intensity": 5, "color": [1, 0, 0]}, "spot_left": {"enable": False}}}
    scene, settings = load_job(write_json(tmp_path, job, "job.json"))
    lamp = next(light for light in scene.lights if light.path.endswith("/lamp"))
    assert lamp.intensity.at(1) == 5 and list(lamp.color.at(1)) == [1, 0, 0]
    assert not any(light.path.endswith("/spot_left") for light in scene.lights)
    assert settings["camera"] == "/World/Cameras/main" and settings["resolution"] == (1280, 720)
    assert settings["output"] == str(tmp_path / "render.####.exr")
    assert main(["validate", str(tmp_path / "job.json")]) == 0


def test_mesh_from_a_usd_file_keeps_that_files_world_space(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "geo").mkdir()
    box = shapes.cube(1.0, name="box")
    stage_scene = Scene(source="geo", meshes=[box], instances=[
        Instance(path="/Box", mesh=0, material=0, transform=Track.constant(compose_trs([2, 0, 0], [0, 0, 0], [1, 1, 1])))],
        cameras=[Camera(path="/Cam", transform=Track.constant(np.eye(4)))])
    write_usd(stage_scene, tmp_path / "geo" / "box.usda")
    doc = {"version": 1, "meters_per_unit": 0.01, "meshes": [{"name": "box", "file": "geo/box.usda", "prim": "/Box"}],
           "instances": [{"name": "box", "mesh": "box"}], "cameras": [{"name": "c"}]}
    path = write_json(tmp_path, doc)
    monkeypatch.chdir(tmp_path / "geo")  # relative paths follow the JSON file, not the working folder
    scene, _ = load_json(path)
    m = scene.instances[0].transform.at(1)
    world = scene.meshes[0].points @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_allclose(world, box.points + [2, 0, 0], atol=1e-6)  # metres in, metres out


def test_cli_convert_refuses_what_it_cannot_do(tmp_path: Path, capsys) -> None:
    assert main(["convert", str(ROOT / "scenes" / "courtyard.usda"), str(tmp_path / "x.usda")]) == 2
    assert main(["convert", str(ROOT / "scenes" / "lambert_plane.json"), str(tmp_path / "x.obj")]) == 1
    assert "name the output .usda" in capsys.readouterr().err


def test_luces_validate_reports_usd_stages_and_exit_codes(tmp_path: Path) -> None:
    bad = write_json(tmp_path, {"version": 1})
    run = subprocess.run([sys.executable, "-m", "renderer.cli", "validate", str(ROOT / "scenes" / "courtyard.usda"),
                          str(bad)], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 1
    lines = run.stdout.splitlines()
    assert lines[0].startswith(f"{ROOT / 'scenes' / 'courtyard.usda'}: ok (USD stage): ")
    assert f"{bad}: not usable" in lines
    assert f"  {bad}:1:1: (top level): missing required property 'meshes'" in lines
    assert "Traceback" not in run.stderr


def test_json_format_doc_is_generated_from_the_current_schema() -> None:
    run = subprocess.run([sys.executable, str(ROOT / "docs" / "make_json_format.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
