"""The registry drives every frame (issue 15): script overrides over the scene's animation, shadow
states by light id, disabled and deleted lights drawing no tiles, shadow maps redrawn exactly when
a change touches them, one evaluation per light per frame, and no shader recompiles throughout.

Rendered for real at 64x64. Scenes: a cube on a ground, lit by sphere lights (six-tile cube maps)
and a spot (one tile).
"""
from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SIZE, attr, camera, ground, light, material, prim, translate, write_stage, xform
from renderer.errors import RenderError, UsageError
from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.plan import PlanSettings, make_plan
from renderer.reference import RayScene
from renderer.reference import render as reference
from renderer.scene import SPHERE, Light, Track
from renderer.scene.camera import look_at
from renderer.shadows.settings import FILTERS
from test_shadows import MISMATCH_LIMIT, visibility_mismatch

ROOT = Path(__file__).resolve().parents[1]
LAMP = np.array([2.0, 2.0, 1.2])
SPOT = np.array([-2.0, 3.0, 0.5])
FRAMES = [1.0, 2.0, 3.0, 4.0]


def cube_prim() -> str:
    return prim("Cube", "/Box", attr("double", "size", 1.0), xform(translate((0.0, 0.5, 0.0))),
                "rel material:binding = </Mat>", meta='    prepend apiSchemas = ["MaterialBindingAPI"]')


def lamp(*lines: str, **inputs) -> str:
    return light("SphereLight", "/Lamp", translate(LAMP), *lines, intensity=inputs.pop("intensity", 20.0),
                 normalize=True, radius=inputs.pop("radius", 0.05), **inputs)


def spot(*lines: str, **inputs) -> str:
    return light("SphereLight", "/Spot", look_at(SPOT, (0.0, 0.0, 0.0)), *lines, intensity=30.0, normalize=True,
                 radius=0.05, shaping_cone_angle=60.0, **inputs)


def stage(folder: Path, *lights: str) -> Path:
    folder.mkdir(exist_ok=True)
    return write_stage(folder, ground(size=12.0), cube_prim(), material(), camera(eye=(3.0, 5.0, 6.0)), *lights,
                       start=1.0, end=4.0)


def renderer(path: Path, ctx, **settings) -> Renderer:
    return Renderer(load_usd(path), RenderSettings(width=SIZE, height=SIZE, **settings), ctx=ctx, frames=FRAMES)


def rgb(img: np.ndarray) -> np.ndarray:
    return img[..., :3].astype(np.float64)


def test_an_override_holds_on_every_later_frame_and_clears_back_to_the_animation(tmp_path, gl_ctx):
    path = stage(tmp_path / "s", lamp())
    r = renderer(path, gl_ctx)
    base = {t: rgb(r.frame(t)) for t in FRAMES}
    compiles = r.registry.compiles
    (lamp_id,) = r.scene_light_ids
    r.registry.update_light(lamp_id, intensity=200.0)
    lit = base[1.0] > 1e-4
    assert lit.sum() > 1000 and (~lit).sum() > 50  # lit ground and the cube's shadow
    for t in FRAMES:
        np.testing.assert_allclose(rgb(r.frame(t))[lit], 10.0 * base[t][lit], rtol=1e-5)
        assert r.frame_counters["shadow_passes"] == 0  # intensity does not touch the shadow map
    r.registry.clear_override(lamp_id, "intensity")
    fresh = renderer(path, gl_ctx)
    for t in FRAMES:
        assert r.frame(t).tobytes() == fresh.frame(t).tobytes(), t
    assert r.registry.compiles == compiles


def test_unknown_inputs_and_ids_are_clear_errors(tmp_path, gl_ctx):
    r = renderer(stage(tmp_path / "s", lamp()), gl_ctx)
    (lamp_id,) = r.scene_light_ids
    with pytest.raises(UsageError, match="no input brightness") as err:
        r.registry.update_light(lamp_id, brightness=2.0)
    assert "intensity" in str(err.value) and "cone_angle" in str(err.value)
    with pytest.raises(UsageError, match=f"no light with id 99.*light ids: {lamp_id}"):
        r.registry.disable_light(99)
    with pytest.raises(UsageError, match="no shadow setting size"):
        r.registry.update_shadow(lamp_id, size=3)
    with pytest.raises(UsageError, match="no override of 'intensity'"):
        r.registry.clear_override(lamp_id, "intensity")


def test_a_disabled_light_is_the_scene_without_it_and_draws_no_tiles(tmp_path, gl_ctx):
    """Compared with the scene whose lamp goes dark from frame 2 on (the same variant and atlas)."""
    both = renderer(stage(tmp_path / "both", lamp(), spot()), gl_ctx, shadow_reuse=False)
    dark = renderer(stage(tmp_path / "dark", lamp(intensity={1.0: 20.0, 2.0: 0.0}), spot()), gl_ctx,
                    shadow_reuse=False)
    both.frame(1.0)
    assert both.frame_counters["shadow_passes"] == 6 + 1
    compiles = both.registry.compiles
    both.registry.disable_light(both.scene_light_ids[0])
    for t in FRAMES[1:]:
        np.testing.assert_allclose(rgb(both.frame(t)), rgb(dark.frame(t)), rtol=1e-5, atol=0.0)
        assert both.frame_counters["shadow_passes"] == 1  # the spot's one tile; the lamp's six are not drawn
    both.registry.enable_light(both.scene_light_ids[0])
    both.frame(1.0)
    assert both.frame_counters["shadow_passes"] == 7 and both.registry.compiles == compiles


def test_disable_shadow_is_shadow_enable_off_in_the_scene(tmp_path, gl_ctx):
    """Compared with the scene whose lamp has shadow:enable = 0 from frame 2 on."""
    r = renderer(stage(tmp_path / "on", lamp(), spot()), gl_ctx)
    off = renderer(stage(tmp_path / "off", lamp(shadow_enable={1.0: True, 2.0: False}), spot()), gl_ctx)
    r.frame(1.0)
    compiles = r.registry.compiles
    r.registry.disable_shadow(r.scene_light_ids[0])
    for t in FRAMES[1:]:
        assert r.frame(t).tobytes() == off.frame(t).tobytes(), t
        assert r.frame_counters["shadow_passes"] == 0
    r.registry.enable_shadow(r.scene_light_ids[0])
    r.frame(1.0)
    assert r.frame_counters["shadow_reuses"] == 2 and r.registry.compiles == compiles  # its map was still right


def test_a_scripted_light_with_create_shadow_casts_the_reference_shadow(tmp_path, gl_ctx):
    """The scripted lamp's visibility (its image over its image with the shadow off) against the
    ray-cast reference of the scene with that lamp in it, with the scene lights' bound."""
    r = renderer(stage(tmp_path / "s", spot()), gl_ctx)
    r.frame(1.0)
    compiles = r.registry.compiles
    r.registry.disable_light(r.scene_light_ids[0])
    scripted = Light("/Scripted", SPHERE, Track.constant(translate(LAMP)), intensity=Track.constant(20.0),
                     normalize=True, radius=Track.constant(0.05))
    light_id = r.registry.create_light(scripted)
    lit = rgb(r.frame(1.0))
    assert r.frame_counters["shadow_passes"] == 0  # no shadow until create_shadow
    r.registry.create_shadow(light_id, resolution=1024, filter="pcf")
    shadowed = rgb(r.frame(1.0))
    assert r.frame_counters["shadow_passes"] == 6 and len(r.atlas.tiles) == 1 + 6
    seen = lit[..., 0] > 1e-6
    visibility = np.where(seen, shadowed[..., 0] / np.where(seen, lit[..., 0], 1.0), np.nan)
    truth_scene = dataclasses.replace(r.scene, lights=[scripted])
    truth = reference(truth_scene, 1.0, SIZE, SIZE).visibility["/Scripted"]
    m = visibility_mismatch(np.nan_to_num(visibility, nan=1.0), truth)
    assert m.shadowed > 10 and m.compared > 1000, m
    assert m.fraction < MISMATCH_LIMIT, m
    assert r.registry.compiles == compiles


def test_a_light_moved_by_a_script_gets_a_fresh_map_and_the_others_keep_theirs(tmp_path, gl_ctx):
    path = stage(tmp_path / "s", lamp(), spot())
    r = renderer(path, gl_ctx)
    r.frame(1.0)
    r.frame(2.0)
    assert (r.frame_counters["shadow_passes"], r.frame_counters["shadow_reuses"]) == (0, 2)  # static scene
    compiles = r.registry.compiles
    moved = LAMP + np.array([-0.8, 0.5, 0.3])
    r.registry.update_light(r.scene_light_ids[0], transform=translate(moved))
    img = r.frame(3.0)
    assert (r.frame_counters["shadow_passes"], r.frame_counters["shadow_reuses"]) == (6, 1)  # lamp redrawn, spot kept
    r.frame(4.0)
    assert (r.frame_counters["shadow_passes"], r.frame_counters["shadow_reuses"]) == (0, 2)  # the new map holds
    folder = tmp_path / "moved"
    folder.mkdir()
    there = renderer(write_stage(folder, ground(size=12.0), cube_prim(), material(), camera(eye=(3.0, 5.0, 6.0)),
                                 light("SphereLight", "/Lamp", translate(moved), intensity=20.0, normalize=True,
                                       radius=0.05), spot(), start=1.0, end=4.0), gl_ctx)
    np.testing.assert_allclose(rgb(img), rgb(there.frame(3.0)), rtol=1e-5, atol=1e-7)
    assert r.registry.compiles == compiles


def test_deleting_a_light_frees_its_shadow_tiles(tmp_path, gl_ctx):
    r = renderer(stage(tmp_path / "s", lamp(), spot()), gl_ctx)
    only_spot = renderer(stage(tmp_path / "spot", spot()), gl_ctx)
    r.frame(1.0)
    assert len(r.atlas.tiles) == 7
    compiles = r.registry.compiles
    r.registry.delete_light(r.scene_light_ids[0])
    img = r.frame(1.0)
    assert len(r.atlas.tiles) == 1 and r.frame_counters["shadow_passes"] == 1  # re-allocated: the spot redrawn
    np.testing.assert_allclose(rgb(img), rgb(only_spot.frame(1.0)), rtol=1e-5, atol=1e-7)
    r.registry.delete_shadow(r.scene_light_ids[1])
    r.frame(1.0)
    assert r.frame_counters["shadow_passes"] == 0 and r.registry.compiles == compiles


class CountingTrack(Track):
    """A track that counts its evaluations."""

    calls = 0

    def at(self, t: float):
        type(self).calls += 1
        return super().at(t)


def test_each_light_is_evaluated_once_per_frame(tmp_path, gl_ctx):
    scene = load_usd(stage(tmp_path / "s", lamp(), spot()))
    for source in scene.lights:
        source.intensity = CountingTrack(source.intensity.times, source.intensity.values)
    r = Renderer(scene, RenderSettings(width=SIZE, height=SIZE), ctx=gl_ctx, frames=FRAMES)
    r.registry.create_light(Light("/Extra", SPHERE, Track.constant(translate((0.0, 2.0, 2.0))),
                                  intensity=CountingTrack(np.zeros(1), np.array([5.0]))))
    CountingTrack.calls = 0
    for t in FRAMES:
        r.frame(t)
        assert r.frame_counters["light_evaluations"] == 3
    assert CountingTrack.calls == 3 * len(FRAMES)


def test_the_plan_and_the_reference_evaluate_each_light_once_per_frame(tmp_path, gl_ctx):
    """The plan and the ray-cast reference build their light states through the registry's one
    light evaluation (renderer/scene/frame.py): once per light per frame, the same records."""
    scene = load_usd(stage(tmp_path / "s", lamp(), spot()))
    for source in scene.lights:
        source.intensity = CountingTrack(source.intensity.times, source.intensity.values)
    CountingTrack.calls = 0
    make_plan(scene, FRAMES, PlanSettings(width=SIZE, height=SIZE), scene.camera())
    assert CountingTrack.calls == len(scene.lights) * len(FRAMES)
    CountingTrack.calls = 0
    reference(scene, FRAMES[0], SIZE, SIZE)
    assert CountingTrack.calls == len(scene.lights)
    r = Renderer(scene, RenderSettings(width=SIZE, height=SIZE), ctx=gl_ctx, frames=FRAMES)
    for t in FRAMES:
        ours, registry = RayScene(scene, t).state.lights, r.frame_state(t).lights
        assert [(a.path, a.emission.rgb.tolist(), a.transform.tolist()) for a in ours] == \
            [(b.path, b.emission.rgb.tolist(), b.transform.tolist()) for b in registry]


def test_editing_the_live_scene_is_an_error(tmp_path, gl_ctx):
    r = renderer(stage(tmp_path / "s", lamp()), gl_ctx)
    r.frame(1.0)
    r.scene.lights[0].transform = Track.constant(translate((0.0, 5.0, 0.0)))
    with pytest.raises(UsageError, match=r"scene.lights\[0\] \(/Lamp\) was edited.*update_light"):
        r.frame(2.0)


def test_a_shadow_the_variant_cannot_draw_is_refused_unless_compiled_in(tmp_path, gl_ctx):
    r = renderer(stage(tmp_path / "s", lamp(shadow_enable=False)), gl_ctx)
    with pytest.raises(Exception, match="SHADOWS.*script_shadows=True"):
        r.registry.create_shadow(r.scene_light_ids[0])
    r = Renderer(r.scene, r.settings, ctx=gl_ctx, frames=FRAMES, script_shadows=True)
    r.frame(1.0)
    compiles = r.registry.compiles
    r.registry.create_shadow(r.scene_light_ids[0], filter="pcss")
    r.frame(1.0)
    assert r.frame_counters["shadow_passes"] == 6 and r.registry.compiles == compiles


def test_a_wider_kernel_than_the_variant_unrolled_is_refused_unless_compiled_in(tmp_path, gl_ctx):
    """Kernels of 1 compile PCF's single tap and a point light's PCSS taps without loops; a
    script that widens one is told what it lacks, and with script_shadows=True draws it."""
    for filt in ("pcf", "pcss"):
        r = renderer(stage(tmp_path / filt, lamp(f'token luces:shadow:filter = "{filt}"', radius=0.3)), gl_ctx)
        with pytest.raises(RenderError, match=f"{filt} loops for luces:shadow:kernel 2.*script_shadows=True"):
            r.registry.update_shadow(r.scene_light_ids[0], kernel=2)
        r = Renderer(r.scene, r.settings, ctx=gl_ctx, frames=FRAMES, script_shadows=True)
        one = r.frame(1.0)
        r.registry.update_shadow(r.scene_light_ids[0], kernel=2)
        assert np.max(np.abs(r.frame(1.0) - one)) > 0.0  # drawn with more taps, not refused


def test_an_auto_filter_a_script_adds_is_what_the_render_draws_it_with(tmp_path, gl_ctx):
    """luces:shadow:filter "auto" is PCSS for an area light in a supersampled render (renderer/
    shadows/settings.py, drawn_filter). A shadow a script gives an area light there, "auto", needs
    PCSS's code, so in a render compiled with PCF only it is refused, naming it; a point light's
    (treatAsPoint) is PCF and is drawn."""
    fill = light("SphereLight", "/Fill", translate((-2.0, 2.0, 0.0)), intensity=5.0, radius=0.3, shadow_enable=False)
    r = renderer(stage(tmp_path / "s", lamp("bool treatAsPoint = 1"), fill), gl_ctx, supersample=2)
    assert r.plan.shadowed[0].filter == "pcf" and "SHADOW_FILTER_PCSS" not in r.registry.variant
    before = r.frame(1.0)
    area = Light("/Area", SPHERE, Track.constant(translate((0.0, 2.0, 2.0))), radius=Track.constant(0.2))
    point = r.registry.create_light(dataclasses.replace(area, path="/Point", treat_as_point=True))
    r.registry.create_shadow(point)
    assert np.max(np.abs(r.frame(1.0) - before)) > 0.0  # the point's light, shadowed with PCF
    with pytest.raises(RenderError, match="/Area needs shader code this render did not compile: .*SHADOW_FILTER_PCSS"):
        r.registry.create_shadow(r.registry.create_light(area))


def test_a_script_that_changes_a_compiled_slots_filter_draws_the_filter_it_asked_for(tmp_path, gl_ctx):
    """The plan compiles the cheapest filter into the first shadowed slot (renderer/plan/variant.py,
    shadow_slot_filters). A script that gives that slot's light another filter moves it out of the
    slot, which holds an inert record: the light is drawn with the filter asked for, as where the
    scene authored it, and without a recompile."""
    pcss = 'token luces:shadow:filter = "pcss"'
    r = renderer(stage(tmp_path / "scripted", lamp(radius=0.5), spot(pcss)), gl_ctx, aovs=("shadow",))
    assert r.plan.variant.shadow_slot_filters == (FILTERS["pcf"],)
    channel = 4 + [s.path for s in r.plan.shadowed].index("/Lamp")  # the lamp's visibility AOV
    as_pcf = r.frame(1.0)[..., channel]
    compiles = r.registry.compiles
    r.registry.update_shadow(r.scene_light_ids[0], filter="pcss")
    scripted = r.frame(1.0)[..., channel]
    assert r.registry.compiles == compiles
    assert r.main_pass.slots[0][0] is None and r.main_pass.slots[1][0].path == "/Lamp"
    authored = renderer(stage(tmp_path / "authored", lamp(pcss, radius=0.5), spot(pcss)), gl_ctx,
                        aovs=("shadow",)).frame(1.0)[..., channel]
    assert np.mean(np.abs(as_pcf - authored) > 0.1) > 0.01  # PCF's hard edge against PCSS's penumbra
    assert np.max(np.abs(scripted - authored)) < 1e-6


def test_drive_lights_example_writes_a_sequence(tmp_path):
    out = tmp_path / "drive.####.exr"
    subprocess.run([sys.executable, str(ROOT / "examples" / "drive_lights.py"), "--output", str(out),
                    "--width", "24", "--height", "16", "--frames", "4"], check=True, cwd=ROOT, timeout=300)
    assert sorted(p.name for p in tmp_path.glob("drive.*.exr")) == [f"drive.{i:04d}.exr" for i in range(1, 5)]
