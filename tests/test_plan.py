"""The render plan (renderer/plan.py) against what a scene needs, and the renderer against the plan.

Without a GL context: the feature bits (shader #defines) and the per-frame pass lists of small
stages, and ``luces inspect``. With the session's GL context: the counters the renderer reports
(in ``Renderer.counters``, per frame in ``Renderer.frame_counters`` and in each EXR's
``luces:counters``) equal the plan, shadow-map reuse changes no pixel, and what the plan leaves out
is really absent from the compiled program.

Frames outside the authored samples are *held* (USD semantics), so a render of frame 100 of a
1..48 stage is the frame-48 image; ``luces inspect --frames`` outside the stage's range plans those
frames like any other and prints no error.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import attr, box_mesh, camera, ground, light, material, mesh, translate, write_stage, xform
import renderer
from renderer.cli import main
from renderer.errors import SceneError
from renderer.io.exr import read_exr
from renderer.io.json_scene import load_json
from renderer.io.usd import load_usd
from renderer.plan import Plan, PlanSettings, make_plan, plan_report
from renderer.render import Renderer, RenderSettings
from renderer.scene import Track, evaluate
from renderer.scene.camera import look_at

ROOT = Path(__file__).resolve().parents[1]
COURTYARD = ROOT / "scenes" / "courtyard.usda"
SKY = ROOT / "scenes" / "env" / "sky.exr"
SPOTS = ["/World/Lights/SpotLeft", "/World/Lights/SpotRight"]
SUN, LAMP = "/World/Lights/Sun", "/World/Lights/Orbit/Lamp"
W, H = 64, 36  # every GL render here is this small (the demo sequence: 32x18)
ALWAYS = {"MAX_LIGHTS"}
SHADOW_BITS = {"SHADOWS", "MAX_SHADOW_TILES", "MAX_SOFT_TEXELS", "SHADOW_FILTER_PCF"}
SH_BITS = {"SH_LIGHTING", "SH_ORDER"}


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch) -> None:
    """SH projections land in this test's own cache, not the user's."""
    monkeypatch.setenv("LUCES_CACHE_DIR", str(tmp_path / "cache"))


# -- stages ------------------------------------------------------------------------------------

def box(path: str, transform, centre=(0.0, 0.5, 0.0), size: float = 1.0) -> str:
    """A cube mesh of edge ``size`` around ``centre`` (object space), placed by ``transform``."""
    points, counts, indices = box_mesh(np.subtract(centre, size / 2), np.add(centre, size / 2))
    return mesh(path, points, counts, indices, xform(transform))


def spot(*lines: str, path: str = "/Spot", eye=(0.0, 6.0, 1.0), target=(0.0, 0.0, 0.0), cone: float = 30.0,
         **inputs) -> str:
    """A small sphere light with a ShapingAPI cone, aimed from ``eye`` at ``target``."""
    return light("SphereLight", path, look_at(eye, target), *lines, intensity=inputs.pop("intensity", 200.0),
                 radius=0.1, normalize=True, shaping_cone_angle=cone, **inputs)


def lamp(*lines: str, path: str = "/Lamp", transform=None, **inputs) -> str:
    """A small point-like sphere light (cube shadow map: six tiles)."""
    transform = translate((2.0, 3.0, 0.0)) if transform is None else transform
    return light("SphereLight", path, transform, *lines, intensity=inputs.pop("intensity", 100.0), radius=0.1,
                 normalize=True, **inputs)


def dome(*lines: str) -> str:
    return light("DomeLight", "/Dome", None, *lines, intensity=1.0)


def stage(folder: Path, *lights: str, extra: tuple[str, ...] = (), start: float = 1.0, end: float = 5.0,
          name: str = "scene.usda") -> Path:
    """A 12 m ground, a 1 m box on it at the origin (unless ``extra`` brings its own casters),
    the Lambert material, a camera, and ``lights``."""
    casters = extra or (box("/Box", np.eye(4)),)
    return write_stage(folder, ground(size=12.0), *casters, material(), camera(eye=(0.0, 7.0, 9.0)), *lights,
                       start=start, end=end, name=name)


def plan_of(path: Path, frames=(1.0,), **settings) -> tuple[Plan, object]:
    scene = load_usd(path)
    plan = make_plan(scene, [float(f) for f in frames], PlanSettings(width=W, height=H, **settings), scene.camera())
    return plan, scene


def passes(plan: Plan, scene, field: str) -> list[list[str]]:
    """Per frame, the paths of the lights in ``FrameWork.<field>``."""
    return [[scene.lights[i].path for i in getattr(w, field)] for w in plan.frames]


# -- feature bits (no GL) ----------------------------------------------------------------------

FEATURES = {
    # case: (lights, settings, exact set of #define names)
    "point-unshadowed": ([lamp(shadow_enable=False)], {}, ALWAYS),
    "point-shadowed": ([lamp()], {}, ALWAYS | SHADOW_BITS),
    "spot-shadowed": ([spot()], {}, ALWAYS | SHADOW_BITS | {"LIGHT_CONES"}),
    "spot-unshadowed": ([spot(shadow_enable=False)], {}, ALWAYS | {"LIGHT_CONES"}),
    "spot-pcss-distance": ([spot('uniform token luces:shadow:filter = "pcss"', shadow_distance=5.0)], {},
                           ALWAYS | (SHADOW_BITS - {"SHADOW_FILTER_PCF"}) | {"SHADOW_FILTER_PCSS", "SHADOW_DISTANCE",
                                                                            "SHADOW_RECEIVER_PLANE", "LIGHT_CONES"}),
    "spot-wide-pcf": ([spot("int luces:shadow:kernel = 4")], {},
                      ALWAYS | SHADOW_BITS | {"SHADOW_RECEIVER_PLANE", "LIGHT_CONES"}),
    "two-filters": ([lamp(), spot('uniform token luces:shadow:filter = "hard"')], {},
                    ALWAYS | SHADOW_BITS | {"SHADOW_FILTER_HARD", "LIGHT_CONES"}),
    "rect": ([light("RectLight", "/Rect", look_at((0.0, 4.0, 1.0), (0.0, 0.0, 0.0)), intensity=10.0,
                    shadow_enable=False)], {}, ALWAYS | {"LIGHT_AREA"}),
    "focus": ([spot(shadow_enable=False, shaping_focus=2.0)], {}, ALWAYS | {"LIGHT_CONES", "LIGHT_FOCUS"}),
    "off-every-frame": ([lamp(intensity=0.0)], {}, ALWAYS),
    "phong": ([lamp(shadow_enable=False)], {"specular_model": "phong"}, ALWAYS | {"SPECULAR_PHONG"}),
    "shadow-aov": ([lamp()], {"aovs": ("shadow",)}, ALWAYS | SHADOW_BITS | {"SHADOW_AOV_TARGETS"}),
    "constant-dome": ([dome(), lamp(shadow_enable=False)], {}, ALWAYS),
    "textured-dome": ([dome(f"asset inputs:texture:file = @{SKY}@")], {}, ALWAYS | SH_BITS),
    "preset-dome": ([dome('string luces:sh:preset = "grace_cathedral"')], {}, ALWAYS | SH_BITS),
    "per-vertex-dome": ([dome('string luces:sh:preset = "grace_cathedral"', "bool luces:sh:perVertex = 1")], {},
                        ALWAYS | SH_BITS | {"SH_PER_VERTEX"}),
    "dome-and-shadows": ([dome(f"asset inputs:texture:file = @{SKY}@"), spot()], {},
                         ALWAYS | SH_BITS | SHADOW_BITS | {"LIGHT_CONES"}),
}


@pytest.mark.parametrize("case", FEATURES)
def test_feature_bits_are_exactly_what_the_scene_uses(tmp_path, case):
    lights, settings, expected = FEATURES[case]
    plan, scene = plan_of(stage(tmp_path, *lights), **settings)
    assert set(plan.defines) == expected
    assert plan.defines["MAX_LIGHTS"] == 128
    shadowed = "SHADOWS" in expected
    assert bool(plan.shadowed) == shadowed
    assert ("shadow code, shadow atlas and depth passes: no light casts shadows" in plan.left_out) == (not shadowed)
    has_sh = "SH_LIGHTING" in expected
    assert ("SH code and SH block: no DomeLight with a texture or SH coefficients" in plan.left_out) == (not has_sh)
    if has_sh:
        assert plan.defines["SH_ORDER"] == 2  # luces:sh:order's default
        assert plan.memory["sh_block"] == 16 * 9
    else:
        assert plan.memory["sh_block"] == 0
    if not shadowed:
        assert plan.atlas_side == 0 and plan.memory["shadow_atlas"] == 0
    assert plan.memory["framebuffer"] == W * H * (16 * (1 + int(plan.defines.get("SHADOW_AOV_TARGETS", 0))) + 4)


def test_why_each_light_is_left_out_of_the_shadow_passes(tmp_path):
    plan, _ = plan_of(stage(tmp_path, lamp(path="/Dark", intensity=0.0), lamp(path="/NoShadow", shadow_enable=False),
                            spot('token visibility = "invisible"', path="/Hidden")))
    assert plan.shadowed == []
    assert plan.left_out[:3] == ["/Dark: light is off on every frame (no light data, no shadow pass)",
                                 "/NoShadow: shadow:enable is false on every frame (no shadow map)",
                                 "/Hidden: light is off on every frame (no light data, no shadow pass)"]
    assert all(w.lights_on == [1] for w in plan.frames)  # only /NoShadow gives light


def test_shadow_aov_targets_hold_four_lights_each(tmp_path):
    lights = [lamp(path=f"/L{i}", transform=translate((i - 2.0, 3.0, 0.0))) for i in range(5)]
    plan, _ = plan_of(stage(tmp_path, *lights), aovs=("shadow",))
    assert plan.defines["SHADOW_AOV_TARGETS"] == 2  # ceil(5 / 4)
    assert [s.aov_channel for s in plan.shadowed] == [0, 1, 2, 3, 4]
    assert [s.first_tile for s in plan.shadowed] == [0, 6, 12, 18, 24]


def test_shadowed_sh_needs_order_two_transfer(tmp_path):
    plan, _ = plan_of(stage(tmp_path, dome('string luces:sh:preset = "grace_cathedral"', "int luces:sh:order = 1",
                                           "bool luces:sh:shadowed = 1")))
    assert set(plan.defines) == ALWAYS | SH_BITS | {"SH_SHADOWED"}
    assert plan.defines["SH_ORDER"] == 2  # raised from 1: transfer vectors are order 2


# -- pass lists (no GL) ------------------------------------------------------------------------

FRAMES = (1.0, 2.0, 3.0, 4.0, 5.0)


def test_a_static_shadowed_light_renders_its_map_once(tmp_path):
    plan, scene = plan_of(stage(tmp_path, lamp()), FRAMES)
    assert passes(plan, scene, "shadow_renders") == [["/Lamp"], [], [], [], []]
    assert passes(plan, scene, "shadow_reuses") == [[], ["/Lamp"], ["/Lamp"], ["/Lamp"], ["/Lamp"]]
    assert [s.tiles for s in plan.shadowed] == [6] and plan.shadowed[0].cube


def test_without_reuse_every_frame_renders(tmp_path):
    plan, scene = plan_of(stage(tmp_path, lamp()), FRAMES, shadow_reuse=False)
    assert passes(plan, scene, "shadow_renders") == [["/Lamp"]] * 5
    assert passes(plan, scene, "shadow_reuses") == [[]] * 5


def test_an_animated_light_renders_while_it_moves_and_is_held_after_its_last_sample(tmp_path):
    moving = lamp(transform={1.0: translate((2.0, 3.0, 0.0)), 3.0: translate((-2.0, 3.0, 0.0))})
    plan, scene = plan_of(stage(tmp_path, moving, spot()), FRAMES)
    assert passes(plan, scene, "shadow_renders") == [["/Lamp", "/Spot"], ["/Lamp"], ["/Lamp"], [], []]
    assert passes(plan, scene, "shadow_reuses") == [[], ["/Spot"], ["/Spot"], ["/Lamp", "/Spot"], ["/Lamp", "/Spot"]]


def test_an_unshadowed_scene_plans_no_shadow_pass_on_any_frame(tmp_path):
    plan, scene = plan_of(stage(tmp_path, lamp(shadow_enable=False), spot(shadow_enable=False)), FRAMES)
    assert passes(plan, scene, "shadow_renders") == [[]] * 5 and passes(plan, scene, "shadow_reuses") == [[]] * 5
    assert passes(plan, scene, "lights_on") == [["/Lamp", "/Spot"]] * 5


def test_lights_switched_off_by_visibility_and_intensity_leave_the_frames_they_are_off(tmp_path):
    blink = spot(attr("token", "visibility", {1.0: '"inherited"', 3.0: '"invisible"', 4.0: '"inherited"'}),
                 path="/Blink")
    fade = lamp(path="/Fade", intensity={1.0: 100.0, 2.0: 0.0, 4.0: 0.0, 5.0: 100.0})
    plan, scene = plan_of(stage(tmp_path, blink, fade), FRAMES)
    # /Blink is invisible on frame 3 only (visibility is held); /Fade's intensity is 0 from 2 to 4
    assert passes(plan, scene, "lights_on") == [["/Blink", "/Fade"], ["/Blink"], [], ["/Blink"], ["/Blink", "/Fade"]]
    # off means no map to keep: a light that comes back renders again
    assert passes(plan, scene, "shadow_renders") == [["/Blink", "/Fade"], [], [], ["/Blink"], ["/Fade"]]
    assert passes(plan, scene, "shadow_reuses") == [[], ["/Blink"], [], [], ["/Blink"]]


def test_the_demo_plan(tmp_path):
    """courtyard.usda over 1..48: the spots once, the sun and the orbiting lamp's six faces every frame."""
    frames = [float(f) for f in range(1, 49)]
    plan, scene = plan_of(COURTYARD, frames)
    assert set(plan.defines) == ALWAYS | SHADOW_BITS | {"LIGHT_CONES"}
    assert [(s.path, s.tiles) for s in plan.shadowed] == [(SUN, 1), (SPOTS[0], 1), (SPOTS[1], 1), (LAMP, 6)]
    renders = passes(plan, scene, "shadow_renders")
    assert renders[0] == [SUN, *SPOTS, LAMP] and renders[1:] == [[SUN, LAMP]] * 47
    assert passes(plan, scene, "shadow_reuses")[1:] == [SPOTS] * 47
    report = plan_report(plan, scene)
    assert report["totals"] == {"shadow_renders": 4 + 2 * 47, "shadow_reuses": 2 * 47,
                                "shadow_tiles_drawn": 48 * (1 + 6) + 2}
    assert report["programs"] == ["surface", "depth"]


# -- luces inspect -----------------------------------------------------------------------------

def test_inspect_json_is_stable_and_is_the_plan():
    """Two separate processes (different hash seeds) print the same bytes, and they are plan_report's."""
    outputs = []
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        run = subprocess.run([sys.executable, "-m", "renderer.cli", "inspect", str(COURTYARD), "--json"],
                             capture_output=True, cwd=ROOT, env=env, timeout=120)
        assert run.returncode == 0, run.stderr.decode()
        outputs.append(run.stdout)
    assert outputs[0] == outputs[1]
    frames = [float(f) for f in range(1, 49)]
    scene = renderer.load(COURTYARD)
    expected = plan_report(make_plan(scene, frames, RenderSettings().plan_settings(), scene.camera()), scene)
    expected["warnings"] = list(scene.warnings) + expected["warnings"]
    assert json.loads(outputs[0]) == json.loads(json.dumps(expected))


def test_inspect_prints_the_plan_for_people(capsys):
    """The readable form goes to the console (stderr, like progress); only --json writes stdout."""
    assert main(["inspect", str(COURTYARD), "--frames", "1:3"]) == 0
    out = capsys.readouterr().err
    assert "frames 1..3 (3)" in out
    assert "1: 4 lights on; shadow maps drawn 4, reused 0" in out
    assert "3: 4 lights on; shadow maps drawn 2, reused 2" in out
    # frame 1: sun, two spots, lamp (1 + 1 + 1 + 6 tiles); frames 2, 3: sun and lamp (7 tiles each)
    assert "totals shadow maps drawn 8 (23 tiles), reused 4" in out


def test_inspect_outside_the_stage_range_plans_held_frames_without_error(capsys):
    """Frames 100..102 of a 1..48 stage: everything is held, so 100 draws all maps once and the
    rest reuse them; nothing is reported as an error."""
    assert main(["inspect", str(COURTYARD), "--frames", "100:102", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    report = json.loads(captured.out)
    assert [f["time"] for f in report["frames"]] == [100.0, 101.0, 102.0]
    assert [len(f["shadow_renders"]) for f in report["frames"]] == [4, 0, 0]
    assert [len(f["shadow_reuses"]) for f in report["frames"]] == [0, 4, 4]
