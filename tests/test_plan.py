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

from conftest import (attr, box_mesh, camera, ground, light, material, mesh, plane_points, prim, translate, write_stage,
                      xform)
import renderer
from renderer.cli import main
from renderer.errors import SceneError
from renderer.io.exr import read_exr
from renderer.io.json_scene import load_json
from renderer.io.usd import load_usd
from renderer.plan import Plan, PlanSettings, make_plan, plan_report
from renderer.plan.planner import slot_filters
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene import Track
from renderer.scene.camera import look_at
from renderer.scene.frame import scene_light
from renderer.shadows.settings import FILTERS

ROOT = Path(__file__).resolve().parents[1]
COURTYARD = ROOT / "scenes" / "courtyard.usda"
SKY = ROOT / "scenes" / "env" / "sky.exr"
SPOTS = ["/World/Lights/SpotLeft", "/World/Lights/SpotRight"]
SUN, LAMP = "/World/Lights/Sun", "/World/Lights/Orbit/Lamp"
W, H = 64, 36  # every GL render here is this small (the demo sequence: 32x18)
ALWAYS = {"MAX_LIGHTS", "SHADOWED_SLOTS", "UNROLLED_SHADOWED", "UNROLLED_LIGHTS"}  # the light block layout
PCF_BITS = {"SHADOW_FILTER_PCF", "SHADOW_PCF_KERNEL"}
SHADOW_BITS = {"SHADOWS", "MAX_SHADOW_TILES", "MAX_SOFT_TEXELS"} | PCF_BITS
SH_BITS = {"SH_LIGHTING", "SH_ORDER"}


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch) -> None:
    """SH projections land in this test's own cache, not the user's."""
    monkeypatch.setenv("LUCES_CACHE_DIR", str(tmp_path / "cache"))


# -- stages ------------------------------------------------------------------------------------

def box(path: str, transform, centre=(0.0, 0.5, 0.0), size: float = 1.0) -> str:
    """A flat-shaded cube mesh of edge ``size`` around ``centre`` (object space), placed by ``transform``."""
    points, counts, indices = box_mesh(np.subtract(centre, size / 2), np.add(centre, size / 2))
    return mesh(path, points, counts, indices, xform(transform), 'uniform token subdivisionScheme = "none"')


def spot(*lines: str, path: str = "/Spot", eye=(0.0, 6.0, 1.0), target=(0.0, 0.0, 0.0), cone: float = 30.0,
         **inputs) -> str:
    """A small treatAsPoint sphere light with a ShapingAPI cone, aimed from ``eye`` at ``target``."""
    return light("SphereLight", path, look_at(eye, target), "bool treatAsPoint = 1", *lines, intensity=inputs.pop("intensity", 200.0),
                 radius=0.1, normalize=True, shaping_cone_angle=cone, **inputs)


def lamp(*lines: str, path: str = "/Lamp", transform=None, **inputs) -> str:
    """A small point-like sphere light, treatAsPoint (no area code; cube shadow map: six tiles)."""
    transform = translate((2.0, 3.0, 0.0)) if transform is None else transform
    return light("SphereLight", path, transform, "bool treatAsPoint = 1", *lines, intensity=inputs.pop("intensity", 100.0), radius=0.1,
                 normalize=True, **inputs)


def area_lamp(*lines: str) -> str:
    """A 0.1 m sphere light shaded as the sphere it is (not treatAsPoint), 3 m up."""
    return light("SphereLight", "/AreaLamp", translate((2.0, 3.0, 0.0)), *lines, intensity=100.0, radius=0.1,
                 normalize=True)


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
                           ALWAYS | (SHADOW_BITS - PCF_BITS) | {"SHADOW_FILTER_PCSS", "SHADOW_DISTANCE",
                                                                            "SHADOW_RECEIVER_PLANE", "LIGHT_CONES"}),
    # PCSS's taps straight-line only where a cube's faces (or a sun's one map) cover all the light
    # reaches and the kernel is 1; a spot's, in its cone only, and wider kernels keep their loops
    "point-pcss": ([lamp('uniform token luces:shadow:filter = "pcss"')], {},
                   ALWAYS | (SHADOW_BITS - PCF_BITS) | {"SHADOW_FILTER_PCSS", "SHADOW_PCSS_UNROLLED",
                                                        "SHADOW_RECEIVER_PLANE"}),
    "point-wide-pcss": ([lamp('uniform token luces:shadow:filter = "pcss"', "int luces:shadow:kernel = 3")], {},
                        ALWAYS | (SHADOW_BITS - PCF_BITS) | {"SHADOW_FILTER_PCSS", "SHADOW_RECEIVER_PLANE"}),
    # "auto" (the default): an area light's shadow is PCSS when supersampled, its taps shared by a
    # pixel's samples (SHADOW_PCSS_SHARE); at 1x PCF, as a point light's is at any sampling
    "area-lamp-1x": ([area_lamp()], {}, ALWAYS | SHADOW_BITS | {"LIGHT_AREA_SHAPES", "AREA_SPHERE_LIGHTS"}),
    "area-lamp-ss2": ([area_lamp()], {"supersample": 2},
                      ALWAYS | (SHADOW_BITS - PCF_BITS) | {"SHADOW_FILTER_PCSS", "SHADOW_PCSS_UNROLLED",
                                                           "SHADOW_PCSS_SHARE", "SHADOW_RECEIVER_PLANE",
                                                           "LIGHT_AREA_SHAPES", "AREA_SPHERE_LIGHTS"}),
    # supersampled, a spot's 4 + 8 taps are straight-line too: fewer than a loop's own cost
    "spot-pcss-ss2": ([spot('uniform token luces:shadow:filter = "pcss"')], {"supersample": 2},
                      ALWAYS | (SHADOW_BITS - PCF_BITS) | {"SHADOW_FILTER_PCSS", "SHADOW_PCSS_UNROLLED", "SHADOW_PCSS_SHARE",
                                                           "SHADOW_RECEIVER_PLANE", "LIGHT_CONES"}),
    "area-lamp-authored-pcf-ss2": ([area_lamp('uniform token luces:shadow:filter = "pcf"')], {"supersample": 2},
                                   ALWAYS | SHADOW_BITS | {"LIGHT_AREA_SHAPES", "AREA_SPHERE_LIGHTS"}),
    "point-ss2": ([lamp()], {"supersample": 2}, ALWAYS | SHADOW_BITS),
    "spot-wide-pcf": ([spot("int luces:shadow:kernel = 4")], {},
                      ALWAYS | SHADOW_BITS | {"SHADOW_RECEIVER_PLANE", "LIGHT_CONES"}),
    "two-filters": ([lamp(), spot('uniform token luces:shadow:filter = "hard"')], {},
                    ALWAYS | SHADOW_BITS | {"SHADOW_FILTER_HARD", "LIGHT_CONES", "SHADOW_SLOT_FILTERS"}),
    "rect": ([light("RectLight", "/Rect", look_at((0.0, 4.0, 1.0), (0.0, 0.0, 0.0)), intensity=10.0,
                    shadow_enable=False)], {}, ALWAYS | {"LIGHT_AREA_SHAPES", "AREA_RECT_LIGHTS"}),
    "sphere-and-disk": ([light("SphereLight", "/Ball", None, intensity=10.0, shadow_enable=False),
                         light("DiskLight", "/Disk", look_at((0.0, 4.0, 1.0), (0.0, 0.0, 0.0)), intensity=10.0,
                               shadow_enable=False)], {},
                        ALWAYS | {"LIGHT_AREA_SHAPES", "AREA_SPHERE_LIGHTS", "AREA_DISK_LIGHTS"}),
    "focus": ([spot(shadow_enable=False, shaping_focus=2.0)], {}, ALWAYS | {"LIGHT_CONES", "LIGHT_FOCUS"}),
    "off-every-frame": ([lamp(intensity=0.0)], {}, ALWAYS),
    "phong": ([lamp(shadow_enable=False)], {"specular_model": "phong"}, ALWAYS),  # a model file, not a define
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
    assert plan.variant.specular_phong == (case == "phong")
    assert plan.defines["MAX_LIGHTS"] == 128
    if case == "two-filters":  # the hard spot's filter in the compiled slot, the PCF lamp's in the loop
        assert plan.defines["SHADOW_SLOT_FILTERS"] == "0"
    if case == "area-lamp-ss2":  # 2 x 2 samples a pixel: each takes a quarter of its 16 + 32 taps
        assert plan.defines["SHADOW_PCSS_SHARE"] == 4 and plan.shadowed[0].filter == "pcss"
    if "SHADOW_PCF_KERNEL" in expected:  # the widest PCF kernel: 1 is the single tap without a loop
        assert plan.defines["SHADOW_PCF_KERNEL"] == (4 if case == "spot-wide-pcf" else 1)
    direct = sum(1 for light in scene.lights if light.kind != "dome")
    assert plan.defines["SHADOWED_SLOTS"] == plan.defines["UNROLLED_SHADOWED"] == len(plan.shadowed)
    assert plan.defines["UNROLLED_LIGHTS"] == direct - len(plan.shadowed)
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
        assert plan.atlas_size == (0, 0) and plan.memory["shadow_atlas"] == 0
    samples = settings.get("supersample", 1) ** 2
    assert plan.memory["framebuffer"] == samples * W * H * (16 * (1 + int(plan.defines.get("SHADOW_AOV_TARGETS", 0))) + 4)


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
    """courtyard.usda over 1..48: the spots once, the sun and the orbiting lamp's six faces every frame;
    its sphere lights (not treatAsPoint) are area lights (docs/radiometry.md)."""
    frames = [float(f) for f in range(1, 49)]
    plan, scene = plan_of(COURTYARD, frames)
    assert set(plan.defines) == ALWAYS | SHADOW_BITS | {"LIGHT_CONES", "LIGHT_AREA_SHAPES", "AREA_SPHERE_LIGHTS",
                                                          "SHADOW_SLOT_FILTERS"}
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
    expected["user_shaders"] = []  # the courtyard binds none (docs/shaders.md)
    assert json.loads(outputs[0]) == json.loads(json.dumps(expected))


def test_inspect_prints_the_plan_for_people(capsys):
    """The readable form is the command's output, on stdout (so `luces inspect s > plan.txt` works)."""
    assert main(["inspect", str(COURTYARD), "--frames", "1:3"]) == 0
    out = capsys.readouterr().out
    assert "frames 1..3 (3)" in out
    assert "1: 4 lights on; shadow maps drawn 4, reused 0" in out
    assert "3: 4 lights on; shadow maps drawn 2, reused 2" in out
    # frame 1: sun, two spots, lamp (1 + 1 + 1 + 6 tiles); frames 2, 3: sun and lamp (7 tiles each)
    assert "totals shadow maps drawn 8 (23 tiles), reused 4" in out
    # the plan's choice for the sun (luces:shadow:cascades 0, the default): one map, grown from 1024 in steps of sqrt(2)
    # until its texels are no larger than the pixels where the camera sees the courtyard's near edge
    assert "orthographic 2896px x1 pcf" in out


def test_inspect_shows_the_filter_a_supersampled_render_draws(capsys):
    """`luces inspect --supersample 2` plans what `luces render --supersample 2` draws: the demo's
    sphere lights' "auto" shadows as PCSS (PCF at 1x), the sun's as PCF either way."""
    for supersample, sphere_filter in ((1, "pcf"), (2, "pcss")):
        assert main(["inspect", str(COURTYARD), "--frames", "1", "--json", "--supersample", str(supersample)]) == 0
        shadows = {light["path"]: light["shadow"]["filter"] for light in json.loads(capsys.readouterr().out)["lights"]}
        assert shadows == {SUN: "pcf", LAMP: sphere_filter, **{spot: sphere_filter for spot in SPOTS}}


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


def moving_caster_stage(folder: Path, b_end=(4.5, 0.0, 3.5), name: str = "scene.usda") -> Path:
    """A spot over the origin (30 degree cone, about 3.5 m wide on the ground) and two boxes: /A
    inside the cone moves between frames 3 and 5; /B outside it (at x = z = 4.5) moves between 5
    and 7 to ``b_end``."""
    a = box("/A", {1.0: np.eye(4), 3.0: np.eye(4), 5.0: translate((0.5, 0.0, 0.0))})
    b = box("/B", {1.0: translate((4.5, 0.0, 4.5)), 5.0: translate((4.5, 0.0, 4.5)), 7.0: translate(b_end)})
    return stage(folder, spot(), extra=(a, b), end=7.0, name=name)


def test_a_caster_moving_inside_a_spots_frustum_forces_its_rerender_on_exactly_those_frames(tmp_path):
    plan, scene = plan_of(moving_caster_stage(tmp_path), range(1, 8))
    # /A moves on 4 and 5 (linear from 3 to 5, held after); /B's move on 6 and 7 is outside the cone
    assert passes(plan, scene, "shadow_renders") == [["/Spot"], [], [], ["/Spot"], ["/Spot"], [], []]


def test_a_caster_moving_outside_a_spots_frustum_and_the_scene_bounds_does_not_rerender_it(tmp_path):
    plan, scene = plan_of(moving_caster_stage(tmp_path, b_end=(9.0, 0.0, 9.0)), range(1, 8))
    assert passes(plan, scene, "shadow_renders") == [["/Spot"], [], [], ["/Spot"], ["/Spot"], [], []]


def test_shadow_enable_samples_switch_the_pass_on_at_frame_ten(tmp_path):
    plan, scene = plan_of(stage(tmp_path, spot(shadow_enable={1.0: False, 10.0: True}), end=12.0), range(1, 13))
    assert [s.path for s in plan.shadowed] == ["/Spot"]
    assert passes(plan, scene, "shadow_renders") == [[]] * 9 + [["/Spot"], [], []]
    assert passes(plan, scene, "shadow_reuses") == [[]] * 9 + [[], ["/Spot"], ["/Spot"]]
    assert all(w.lights_on == [0] for w in plan.frames)  # the light itself is on throughout


# -- with a GL context: the renderer does what the plan says -----------------------------------

def planned(plan: Plan, t: float) -> dict[str, int]:
    """The counters one frame must report: tiles drawn and maps reused, as the plan says."""
    work = next(w for w in plan.frames if w.time == t)
    tiles = plan.shadowed_by_index()
    return {"shadow_passes": sum(tiles[i].tiles for i in work.shadow_renders),
            "shadow_reuses": len(work.shadow_reuses), "main_passes": 1, "frames": 1}


def render_frames(path: Path, ctx, frames, **settings) -> tuple[Renderer, dict[float, np.ndarray]]:
    """Render ``frames`` in order (W x H): (the renderer, {t: pixels}), checking every frame's
    counters against the plan as it goes."""
    r = Renderer(load_usd(path), RenderSettings(width=W, height=H, **settings), ctx=ctx,
                 frames=[float(f) for f in frames])
    images = {}
    for t in frames:
        images[float(t)] = r.frame(float(t))
        got = {k: r.frame_counters[k] for k in ("shadow_passes", "shadow_reuses", "main_passes", "frames")}
        assert got == planned(r.plan, float(t)), f"frame {t}"
    return r, images


def test_no_shadowed_light_means_no_atlas_and_no_shadow_code(tmp_path, gl_ctx):
    bare = stage(tmp_path, lamp(shadow_enable=False), spot(shadow_enable=False), name="bare.usda")
    r, images = render_frames(bare, gl_ctx, (1, 2))
    assert r.atlas is None and "SHADOWS" not in r.plan.defines
    members = set(r.program)
    assert "ShadowBlock" not in members and not any("shadow" in m.lower() or "atlas" in m for m in members)
    assert r.registry.compiles == r.counters.programs_compiled == 1  # the surface program; no depth program
    assert r.counters.shadow_passes == 0 and r.counters.shadow_reuses == 0
    assert float(images[1.0][..., :3].max()) > 0.0  # it did light the scene
    # the same stage with the spot's shadow on: the atlas and the shadow code are there
    shadowed = stage(tmp_path, lamp(shadow_enable=False), spot(), name="shadowed.usda")
    r, _ = render_frames(shadowed, gl_ctx, (1, 2))
    assert r.atlas is not None and "ShadowBlock" in set(r.program) and r.registry.compiles == 2
    assert r.counters.shadow_passes == 1 and r.counters.shadow_reuses == 1


@pytest.mark.parametrize("case, lines, sh", [
    ("no-dome", [], False),
    ("constant-dome", [dome()], False),
    ("preset-dome", [dome('string luces:sh:preset = "grace_cathedral"')], True),
])
def test_sh_code_only_with_a_dome_that_needs_it(tmp_path, gl_ctx, case, lines, sh):
    r, images = render_frames(stage(tmp_path, lamp(shadow_enable=False), *lines), gl_ctx, (1,))
    assert ("SHBlock" in set(r.program)) == sh and (r.sh_ubo is not None) == sh
    assert ("SH_LIGHTING" in r.plan.defines) == sh and r.registry.compiles == 1
    assert float(images[1.0][..., :3].max()) > 0.0


def test_the_demo_sequence_follows_its_plan_and_reuse_changes_no_pixel(tmp_path, gl_ctx):
    """All 48 frames of courtyard.usda at 32x18 into float EXRs, with reuse and without: the spots'
    maps are drawn once, the sun's and the lamp's on every frame; every EXR's luces:counters is
    the plan's; the two sequences' pixels are identical bit for bit."""
    from renderer.gl import light_block
    from renderer.frame_loop import render_sequence

    scene = renderer.load(COURTYARD)
    frames = [float(f) for f in range(1, 49)]
    results, plans = {}, {}
    for reuse in (True, False):
        out = tmp_path / ("reuse" if reuse else "fresh")
        settings = RenderSettings(width=32, height=18, half=False, shadow_reuse=reuse)
        results[reuse] = render_sequence(scene, frames, str(out / "demo.####.exr"), settings, show_progress=False,
                                         ctx=gl_ctx, on_plan=lambda p, r=reuse: plans.__setitem__(r, p))
    plan = plans[True]
    assert [len(w.shadow_renders) for w in plan.frames] == [4] + [2] * 47  # sun, spots, lamp; then sun, lamp
    totals = {reuse: results[reuse].counters for reuse in results}
    assert (totals[True].shadow_passes, totals[True].shadow_reuses) == (48 * (1 + 6) + 2, 2 * 47)
    assert (totals[False].shadow_passes, totals[False].shadow_reuses) == (48 * (1 + 1 + 1 + 6), 0)
    block = light_block.block_size()
    for reuse in results:  # geometry once, then one light block per frame
        assert totals[reuse].bytes_uploaded == plan.memory["geometry"] + 48 * block
        assert totals[reuse].programs_compiled == 2
    for t in frames:
        name = f"demo.{int(t):04d}.exr"
        pixels = {}
        for reuse in (True, False):
            image, spec = read_exr(tmp_path / ("reuse" if reuse else "fresh") / name)
            pixels[reuse] = image
            counters = json.loads(spec.getattribute("luces:counters"))
            assert counters["programs_compiled"] == 2
            frame = counters["frame"]
            assert {k: frame[k] for k in planned(plans[reuse], t)} == planned(plans[reuse], t), (reuse, t)
            assert frame["bytes_uploaded"] == block
        assert pixels[True].dtype == np.float32 and pixels[True].tobytes() == pixels[False].tobytes(), t
    assert float(pixels[True][..., :3].max()) > 0.0


def test_a_moving_caster_rerenders_the_spot_and_reuse_stays_exact(tmp_path, gl_ctx):
    path = moving_caster_stage(tmp_path)
    frames = range(1, 8)
    reused, with_reuse = render_frames(path, gl_ctx, frames)
    _, fresh = render_frames(path, gl_ctx, frames, shadow_reuse=False)
    assert reused.counters.shadow_passes == 3 and reused.counters.shadow_reuses == 4  # drawn on 1, 4, 5
    for t in with_reuse:
        assert with_reuse[t].tobytes() == fresh[t].tobytes(), t
    assert with_reuse[3.0].tobytes() == with_reuse[2.0].tobytes()  # nothing moves before frame 3
    assert with_reuse[5.0].tobytes() != with_reuse[3.0].tobytes()  # /A (and its shadow) moved


def test_the_shadow_appears_exactly_at_frame_ten(tmp_path, gl_ctx):
    path = stage(tmp_path, spot(eye=(3.0, 4.0, 0.0), shadow_enable={1.0: False, 10.0: True}), end=12.0)
    r, images = render_frames(path, gl_ctx, range(1, 13))
    assert r.counters.shadow_passes == 1 and r.counters.shadow_reuses == 2
    for t in range(2, 10):
        assert images[float(t)].tobytes() == images[1.0].tobytes(), t
    before, after = images[9.0][..., :3], images[10.0][..., :3]
    # light from (3, 4, 0) over the box's far top edge (x = -0.5, y = 1) reaches the ground at
    # x = -0.5 - 3.5 / 3 = -1.67: the ground strip -1.5 < x < -0.75, |z| < 0.3 is deep in shadow
    ground_hit = plane_points(r, t=10.0)
    umbra = (ground_hit[..., 0] > -1.5) & (ground_hit[..., 0] < -0.75) & (np.abs(ground_hit[..., 2]) < 0.3)
    assert umbra.sum() >= 6
    assert np.all(before[umbra] > 0.05) and np.all(after[umbra] == 0.0)
    assert np.all(after <= before)  # a shadow only takes light away
    assert images[11.0].tobytes() == images[10.0].tobytes() == images[12.0].tobytes()


# -- frames outside the authored samples -------------------------------------------------------

def test_frames_outside_the_samples_are_held(tmp_path, gl_ctx):
    """A 1..48 stage whose light moves and brightens from 1 to 48: frame 100 is frame 48's image,
    frame -5 frame 1's."""
    moving = lamp(transform={1.0: translate((2.0, 3.0, 0.0)), 48.0: translate((-2.0, 3.0, 1.0))},
                  intensity={1.0: 50.0, 48.0: 150.0})
    path = stage(tmp_path, moving, spot(), end=48.0)
    _, images = render_frames(path, gl_ctx, (47, 48, 100, 1, -5))
    assert images[100.0].tobytes() == images[48.0].tobytes()
    assert images[-5.0].tobytes() == images[1.0].tobytes()
    assert images[47.0].tobytes() != images[48.0].tobytes()


def test_a_transform_authored_past_the_end_is_held_at_its_last_sample_like_usd():
    from pxr import Usd, UsdGeom

    scene = load_usd(COURTYARD)
    lamp_light = next(light for light in scene.lights if light.path == LAMP)
    stage_ = Usd.Stage.Open(str(COURTYARD))
    usd = UsdGeom.Xformable(stage_.GetPrimAtPath(LAMP)).ComputeLocalToWorldTransform(100.0)
    expected = np.array(usd.ExtractTranslation())  # (5, 3, 0): a full turn
    assert np.allclose(np.asarray(scene_light(0, lamp_light, 100.0).transform)[:3, 3], expected, atol=1e-6)


# -- bad input ---------------------------------------------------------------------------------

def test_usd_text_sorts_out_of_order_samples_and_keeps_the_last_duplicate(tmp_path):
    """USD's text reader orders timeSamples and lets a repeated time's last value win: Luces sees
    strictly increasing times, and plans with those values."""
    path = stage(tmp_path, prim("SphereLight", "/A", "float inputs:intensity.timeSamples = {5: 10, 1: 2, 3: 4}"),
                 prim("SphereLight", "/B", "float inputs:intensity.timeSamples = {1: 2, 3: 0, 3: 9}"))
    plan, scene = plan_of(path, FRAMES)
    a, b = scene.lights
    assert a.intensity.times.tolist() == [1.0, 3.0, 5.0] and a.intensity.values.tolist() == [2.0, 4.0, 10.0]
    assert b.intensity.times.tolist() == [1.0, 3.0] and b.intensity.values.tolist() == [2.0, 9.0]
    assert all(w.lights_on == [0, 1] for w in plan.frames)  # /B's 0 at frame 3 was overwritten by 9


def json_scene(folder: Path, keyframes: list[dict]) -> Path:
    doc = json.loads((ROOT / "scenes" / "lambert_plane.json").read_text())
    doc.pop("$schema")
    doc.pop("render")
    doc["lights"][0]["intensity"] = {"keyframes": keyframes}
    path = folder / "scene.json"
    path.write_text(json.dumps(doc, indent=2))
    return path


@pytest.mark.parametrize("times, message", [
    ((1, 5, 3), "keyframe time 3 is not after the previous one (5)"),
    ((1, 3, 3), "keyframe time 3 is not after the previous one (3)"),
])
def test_json_keyframes_out_of_order_or_duplicated_are_located_errors(tmp_path, capsys, times, message):
    path = json_scene(tmp_path, [{"time": t, "value": 1.0} for t in times])
    with pytest.raises(SceneError) as err:
        load_json(path)
    assert err.value.where == "lights/0/intensity/keyframes/2/time" and err.value.message == message
    assert err.value.hint == "list keyframes in increasing time, each time once"
    assert main(["inspect", str(path)]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"luces inspect: error: {path}:") and message in lines[0], lines


@pytest.mark.parametrize("times", [(1.0, 3.0, 2.0), (1.0, 2.0, 2.0)])
def test_a_track_refuses_times_that_do_not_increase(times):
    with pytest.raises(ValueError, match="time samples must be strictly increasing"):
        Track.sampled(times, [1.0, 2.0, 3.0])


def test_a_sample_whose_shape_changes_is_a_scene_error(tmp_path, capsys):
    """An array-valued input whose length changes from one sample to the next."""
    shader = prim("Shader", "S", 'uniform token info:id = "UsdPreviewSurface"', "token outputs:surface",
                  "color3f[] inputs:diffuseColor.timeSamples = {1: [(1, 0, 0)], 2: [(1, 0, 0), (0, 1, 0)]}")
    mat = prim("Material", "/Mat", "token outputs:surface.connect = </Mat/S.outputs:surface>", shader)
    path = write_stage(tmp_path, ground(), mat, camera(), lamp(), start=1.0, end=2.0)
    with pytest.raises(SceneError) as err:
        load_usd(path)
    assert err.value.message == "attribute inputs:diffuseColor changes type between time samples"
    assert err.value.file == str(path) and err.value.where == "/Mat/S"
    assert main(["inspect", str(path)]) == 1
    assert capsys.readouterr().err.count("\n") == 1


def clip_stage(folder: Path) -> Path:
    """A light whose intensity comes from two value clips: float samples, then color3f samples
    (the one way a real stage gives one attribute samples of two types)."""
    (folder / "a.usda").write_text('#usda 1.0\ndef SphereLight "L"\n{\n'
                                   "    float inputs:intensity.timeSamples = {1: 5, 2: 6}\n}\n")
    (folder / "b.usda").write_text('#usda 1.0\ndef SphereLight "L"\n{\n'
                                   "    color3f inputs:intensity.timeSamples = {3: (1, 2, 3), 4: (1, 2, 3)}\n}\n")
    clips = ('    clips = {\n        dictionary default = {\n'
             '            asset[] assetPaths = [@./a.usda@, @./b.usda@]\n'
             '            double2[] active = [(1, 0), (3, 1)]\n            string primPath = "/L"\n        }\n    }')
    return write_stage(folder, ground(), material(), camera(), f'def SphereLight "L" (\n{clips}\n)\n{{\n}}\n',
                       start=1.0, end=4.0)


def test_an_attribute_whose_clips_change_its_type_is_a_scene_error(tmp_path):
    path = clip_stage(tmp_path)
    with pytest.raises(SceneError, match="attribute inputs:intensity changes type between time samples"):
        load_usd(path)


def test_the_compiled_shadow_slots_take_the_cheapest_filters():
    """The shadowed slots with constant indices (all but the last unrolled one) have the cheapest
    planned filters compiled in, so the do-while's slot, which runs every filter compiled in, holds
    the dearest (renderer/plan/planner.py, slot_filters)."""
    assert slot_filters(["pcss", "pcf", "hard", "pcf"], 4) == (FILTERS["hard"], FILTERS["pcf"], FILTERS["pcf"])
    assert slot_filters(["pcss", "pcf"], 2) == (FILTERS["pcf"],)
    assert slot_filters(["pcf"], 1) == ()
    scene = renderer.load(Path(__file__).resolve().parents[1] / "scenes" / "courtyard.usda")
    plan = make_plan(scene, [1.0], PlanSettings(width=64, height=36), scene.camera())
    assert plan.variant.shadow_slot_filters == (FILTERS["pcf"],) * 3  # sun and spots; the lamp in the loop
    assert plan.variant.defines()["SHADOW_SLOT_FILTERS"] == "1,1,1"
