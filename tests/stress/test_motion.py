"""Stress cases about time: a light that jumps across the scene between two frames and a caster on
an animation curve with a huge derivative. No shadow map may be stale: each frame's shadow AOV is
compared with that frame's exact reference, and shadow-map reuse must not change a single bit."""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from helpers import (MISMATCH_LIMIT, aov, frames_of, instance_index, load_case, record, render_frames,
                     run_case, scene_file, visibility_mismatch)
from make_stress import STIFF_AT, STIFF_STEP
from renderer.reference import render as reference
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene.frame import frame_state

SUBFRAMES = [STIFF_AT, STIFF_AT + STIFF_STEP / 2, STIFF_AT + STIFF_STEP, STIFF_AT + 0.5, STIFF_AT + 1.0]


def _worst_mismatch(run) -> float:
    return max(run.mismatch(t, s.path).fraction for t in run.frames for s in run.renderer.plan.shadowed)


def _reuse_changes_nothing(scene, ctx, frames: list[float]) -> int:
    """Frames whose pixels differ between shadow_reuse on and off."""
    _, reused = render_frames(scene, ctx, frames)
    _, fresh = render_frames(scene, ctx, frames, shadow_reuse=False)
    return sum(not np.array_equal(reused[t], fresh[t]) for t in frames)


def test_a_light_jumping_between_frames_leaves_no_stale_shadow(gl_ctx, tmp_path, record_property):
    """Every frame's AOV as that frame's reference (< 0.5 %); the shadow moves on frame 6; the
    plan renders the map on frames 1 and 6 only and reuses it otherwise; reuse off: same bits."""
    run = run_case("light_jump", gl_ctx, tmp_path, record_property)
    moved = int(np.count_nonzero(aov(run.renderer, run.frames[5.0], "/World/Lamp") !=
                                 aov(run.renderer, run.frames[6.0], "/World/Lamp")))
    rendered = [w.time for w in run.renderer.plan.frames if w.shadow_renders]
    differ = _reuse_changes_nothing(run.scene, gl_ctx, list(run.frames))
    record(record_property, worst_mismatch=_worst_mismatch(run), moved_pixels=moved, reuse_differs=differ)
    assert _worst_mismatch(run) < MISMATCH_LIMIT and moved > 100
    assert rendered == [1.0, 6.0] and differ == 0


def test_a_stiff_curve_leaves_no_stale_shadow(gl_ctx, tmp_path, record_property):
    """The cube moving 2 m in 1e-3 time codes: every integer frame's AOV as its reference, the map
    rendered again on frame 6, reuse off gives the same bits; so do the sub-frames around the jump."""
    run = run_case("stiff_motion", gl_ctx, tmp_path, record_property)
    rendered = [w.time for w in run.renderer.plan.frames if w.shadow_renders]
    sub_r, sub = render_frames(run.scene, gl_ctx, SUBFRAMES)
    sub_mismatch = max(visibility_mismatch(aov(sub_r, sub[t], "/World/Lamp"),
                                           reference(run.scene, t, 64, 64).visibility["/World/Lamp"]).fraction
                       for t in SUBFRAMES)
    differ = _reuse_changes_nothing(run.scene, gl_ctx, sorted(set(frames_of(run.scene) + SUBFRAMES)))
    record(record_property, worst_mismatch=_worst_mismatch(run), subframe_mismatch=sub_mismatch, reuse_differs=differ)
    assert _worst_mismatch(run) < MISMATCH_LIMIT and sub_mismatch < MISMATCH_LIMIT
    assert rendered == [1.0, 6.0] and differ == 0


def _box_x(times: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The stiff cube's x at ``times``: (Luces' Scene, USD's own ComputeLocalToWorldTransform)."""
    scene = load_case("stiff_motion")
    index = instance_index(scene, "/World/Box")
    ours = np.array([np.asarray(frame_state(scene, t).instances[index].transform)[0, 3] for t in times])
    stage = Usd.Stage.Open(str(scene_file("stiff_motion")))
    box = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Box"))
    usd = np.array([box.ComputeLocalToWorldTransform(t)[3][0] for t in times])
    return ours, usd


def test_a_stiff_curve_does_not_overshoot(record_property):
    """Sampled densely (and around the jump), x stays within the authored [-1, 1] and is monotone,
    and it is USD's value at every integer frame."""
    times = sorted(set(np.linspace(1.0, 10.0, 901).tolist() + SUBFRAMES))
    ours, _ = _box_x(times)
    integer = [float(t) for t in range(1, 11)]
    at_frames, usd_frames = _box_x(integer)
    record(record_property, case="stiff_motion", x_min=float(ours.min()), x_max=float(ours.max()),
           frame_error=float(np.max(np.abs(at_frames - usd_frames))))
    assert ours.min() >= -1.0 and ours.max() <= 1.0 and np.all(np.diff(ours) >= 0.0)
    assert np.array_equal(at_frames, usd_frames)


def test_a_stiff_curve_between_frames_follows_usd(record_property):
    """Between frames, the Scene's transform is USD's interpolation of the authored samples (1e-9 m)."""
    ours, usd = _box_x(SUBFRAMES)
    record(record_property, case="stiff_motion", subframe_error_m=float(np.max(np.abs(ours - usd))))
    assert np.max(np.abs(ours - usd)) < 1e-9, dict(zip(SUBFRAMES, zip(ours.tolist(), usd.tolist())))


def test_frames_rendered_out_of_order_get_their_own_shadows(gl_ctx, record_property):
    """A Renderer planned over frames 1-10 renders frame 6, then 5: frame 5 as when rendered in order."""
    scene = load_case("light_jump")
    frames = frames_of(scene)
    _, in_order = render_frames(scene, gl_ctx, frames)
    r = Renderer(scene, RenderSettings(width=64, height=64, aovs=("shadow",)), ctx=gl_ctx, frames=frames)
    try:
        r.frame(6.0)
        five = r.frame(5.0)
        passes = r.frame_counters["shadow_passes"]
    finally:
        r.release()
    differ = int(np.count_nonzero(aov(r, five, "/World/Lamp") != aov(r, in_order[5.0], "/World/Lamp")))
    mismatch = visibility_mismatch(aov(r, five, "/World/Lamp"), reference(scene, 5.0, 64, 64).visibility["/World/Lamp"])
    record(record_property, case="light_jump", differing_pixels=differ, mismatch=mismatch.fraction,
           shadow_passes_for_frame_5=passes)
    assert differ == 0 and mismatch.fraction < MISMATCH_LIMIT
