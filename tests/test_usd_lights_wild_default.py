"""The default light (renderer/lighting/default_light.py): a stage with no lights warns and is lit
by a camera light; with ``none`` it warns and renders black; a stage with lights gets none.

The camera light is a DistantLight of angle 0 and intensity pi along the camera's view, so a
Lambertian ground of albedo rho seen from ``eye`` shows rho * cos(theta), theta between the ground's
normal and the direction back to the camera: the same at every pixel."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from conftest import camera, ground, light, material, write_stage
from renderer import load, load_with_settings
from renderer.cli import main
from renderer.frame_loop import Renderer, RenderSettings
from renderer.lighting.default_light import CAMERA_LIGHT

RHO = 0.5
EYE = np.array([0.0, 4.0, 6.0])
SCENES = Path(__file__).resolve().parents[1] / "scenes"


def dark_stage(folder: Path, *lights: str) -> Path:
    return write_stage(folder, ground(), material(diffuse=(RHO,) * 3), camera(eye=tuple(EYE)), *lights)


def frame(scene, gl_ctx) -> np.ndarray:
    return Renderer(scene, RenderSettings(width=32, height=32), ctx=gl_ctx).frame(1.0)


def test_light_less_stage_warns_and_is_lit_from_the_camera(tmp_path, gl_ctx):
    scene = load(dark_stage(tmp_path))
    assert [light.path for light in scene.lights] == [CAMERA_LIGHT]
    warned = [w for w in scene.warnings if "no lights" in w]
    assert len(warned) == 1 and "camera light" in warned[0] and "\n" not in warned[0]
    img = frame(scene, gl_ctx)
    cos = EYE[1] / np.linalg.norm(EYE)
    expected = RHO * cos
    ground_px = img[..., 3] > 0
    assert ground_px.mean() > 0.3
    assert np.allclose(img[..., :3][ground_px], expected, rtol=0.01), (img[..., 0][ground_px].min(), expected)


def test_default_light_none_renders_black_with_a_warning(tmp_path, gl_ctx):
    scene = load(dark_stage(tmp_path), default_light="none")
    assert scene.lights == []
    assert [w for w in scene.warnings if "no lights: it renders black" in w]
    img = frame(scene, gl_ctx)
    assert np.all(img[..., :3] == 0.0)


def test_a_stage_with_lights_gets_no_extra_one(tmp_path):
    lit = dark_stage(tmp_path, light("SphereLight", "/Bulb", None, intensity=0.0))  # a light, even a dark one
    scene = load(lit)
    assert [light.path for light in scene.lights] == ["/Bulb"]
    assert not [w for w in scene.warnings if "no lights" in w]


def test_json_render_setting_and_the_python_argument(tmp_path):
    doc = json.loads((SCENES / "lambert_plane.json").read_text())
    doc["lights"] = []
    doc["render"]["default_light"] = "none"
    doc["render"]["output"] = str(tmp_path / "out.####.exr")
    path = tmp_path / "dark.json"
    path.write_text(json.dumps(doc))
    scene, settings = load_with_settings(path)
    assert settings["default_light"] == "none" and scene.lights == []
    scene, _ = load_with_settings(path, default_light="camera")  # the caller (command line) wins
    assert [light.path for light in scene.lights] == [CAMERA_LIGHT]


def test_validate_reports_the_default_light(tmp_path, capsys):
    stage = dark_stage(tmp_path)
    assert main(["validate", str(stage)]) == 0
    out = capsys.readouterr().out
    assert "lights: 1 distant" in out and "lighting it with a camera light" in out
    assert main(["validate", "--default-light", "none", str(stage)]) == 0
    out = capsys.readouterr().out
    assert "lights: none" in out and "it renders black" in out
