"""Stress cases about size: one scene at 1 mm and 10 km scale (written with scaled coordinates and
with metersPerUnit), and camera clipping ranges from 0.1..100 m to 1e-4..1e5 m."""
from __future__ import annotations

import numpy as np
import pytest

from helpers import (MISMATCH_LIMIT, aov, hit_mask, instance_index, interior, load_case, record,
                     render_frames, run_case, visibility_mismatch)
from make_stress import CLIP_RANGES, PLATE_GAP, SCALES, SPECK_DISTANCE, tag

SCALE_CASES = [f"scale_{tag(s)}_{how}" for s in SCALES for how in ("coords", "mpu")]
DEPTH_BITS = 24  # the main pass's depth buffer without reversed float depth (moderngl's GL_DEPTH_COMPONENT24)


@pytest.fixture(scope="module")
def unit_scale(gl_ctx):
    """scale_1 rendered once: (renderer, pixels)."""
    r, frames = render_frames(load_case("scale_1"), gl_ctx, [1.0])
    return r, frames[1.0]


@pytest.mark.parametrize("name", SCALE_CASES)
def test_a_scaled_scene_renders_the_same_image(gl_ctx, tmp_path, record_property, unit_scale, name):
    """The same image as scale_1 within 1e-4 of its peak on interior pixels, the same shadows (AOV
    mismatch against scale_1's < 0.5 %), the reference's shadows."""
    run = run_case(name, gl_ctx, tmp_path, record_property)
    base_r, base = unit_scale
    image, ref = run.frames[1.0], run.refs[1.0]
    use = interior(ref)
    difference = float(np.max(np.abs(image[..., :3] - base[..., :3])[use])) / float(np.max(base[..., :3]))
    worst = max(visibility_mismatch(aov(run.renderer, image, s.path), aov(base_r, base, s.path)).fraction
                for s in run.renderer.plan.shadowed)
    record(record_property, difference_to_scale_1=difference, aov_mismatch_to_scale_1=worst)
    assert use.sum() > 2000 and difference < 1e-4
    assert worst < MISMATCH_LIMIT
    assert all(run.numbers[k] < MISMATCH_LIMIT for k in run.numbers if k.startswith("mismatch["))
    assert run.numbers["interior_error"] < 1e-4


@pytest.mark.parametrize("scale", SCALES, ids=tag)
def test_metres_per_unit_and_scaled_coordinates_agree(gl_ctx, record_property, scale):
    """Writing the scale with metersPerUnit or into the coordinates gives the same Scene up to
    float rounding, hence the same image within float32 rounding."""
    _, by_coords = render_frames(load_case(f"scale_{tag(scale)}_coords"), gl_ctx, [1.0])
    _, by_units = render_frames(load_case(f"scale_{tag(scale)}_mpu"), gl_ctx, [1.0])
    a, b = by_coords[1.0], by_units[1.0]
    difference = float(np.max(np.abs(a[..., :3] - b[..., :3]))) / float(np.max(a[..., :3]))
    aov_differs = int(np.count_nonzero(a[..., 4:] != b[..., 4:]))
    record(record_property, case=f"scale_{tag(scale)}_coords, _mpu", difference=difference,
           aov_values_differing=aov_differs)
    assert difference <= 1e-5 and aov_differs <= 0.001 * a[..., 4:].size


def _clip_params() -> list:
    return [pytest.param(f"clip_{tag(near)}_{tag(far)}", near, id=f"clip_{tag(near)}_{tag(far)}")
            for near, far in CLIP_RANGES]


@pytest.mark.parametrize("name, near", _clip_params())
def test_clipping_range_keeps_visibility_and_shadows(gl_ctx, tmp_path, record_property, name, near):
    """Every interior pixel of the red plate 2 mm above the ground shows the plate (within 5 % of
    the reference); the sun's shadow AOV as the reference (shadow maps do not use the camera's
    clipping range). The main pass has reversed float depth (renderer/gl/depth.py); it also narrows
    the range to the visible bounds (scene/camera.py fitted_clipping_range), which is what a GL
    without float depth relies on: 24-bit depth with the authored near plane would resolve only
    z^2 / (near 2^24) = 17 mm at the plate for near 1e-4 m."""
    run = run_case(name, gl_ctx, tmp_path, record_property, size=CLIP_SIZE)
    plate, wrong = _plate_pixels(run, run.frames[1.0])
    record(record_property, plate_pixels=int(plate.sum()), wrong_surface=wrong,
           depth_step_at_plate_with_authored_near_m=_depth_step_24_bit(run, plate, near),
           plate_gap_m=PLATE_GAP)
    assert plate.sum() > 300
    assert run.numbers["mismatch[Sun]"] < MISMATCH_LIMIT
    assert wrong == 0, f"{wrong} of {int(plate.sum())} plate pixels show another surface"


def test_reversed_float_depth_holds_from_2e_4_m_to_6_m(gl_ctx, tmp_path, record_property):
    """A speck 2e-4 m from the camera is in view, so the clipping range cannot be narrowed past it:
    with reversed float depth (renderer/gl/depth.py) every plate pixel still shows the plate. The
    same frame in 24-bit depth (reversed_depth=False) shows the ground through the plate, which is
    what makes this case need the float buffer."""
    run = run_case("clip_1e-4_1e5_speck", gl_ctx, tmp_path, record_property, size=CLIP_SIZE)
    plate, wrong = _plate_pixels(run, run.frames[1.0])
    speck = hit_mask(run.refs[1.0], instance_index(run.scene, "/World/Speck"))
    _, fixed = render_frames(run.scene, gl_ctx, [1.0], CLIP_SIZE, reversed_depth=False)
    _, wrong_in_24_bits = _plate_pixels(run, fixed[1.0])
    record(record_property, depth=run.renderer.depth.description, plate_pixels=int(plate.sum()),
           speck_pixels=int(speck.sum()), wrong_surface=wrong, wrong_surface_in_24_bits=wrong_in_24_bits,
           depth_step_at_plate_in_24_bits_m=_depth_step_24_bit(run, plate, SPECK_DISTANCE))
    assert run.renderer.depth.reversed, "this GL offers no glClipControl / float depth"
    assert plate.sum() > 150 and speck.sum() > 50
    assert run.numbers["mismatch[Sun]"] < MISMATCH_LIMIT
    assert wrong == 0, f"{wrong} of {int(plate.sum())} plate pixels show another surface"
    assert wrong_in_24_bits > 0.1 * plate.sum(), "the 24-bit contrast no longer fights: the case lost its point"


CLIP_SIZE = 128  # depth fighting comes in stripes narrower than 64x64's pixels


def _plate_pixels(run, image: np.ndarray) -> tuple[np.ndarray, int]:
    """The interior pixels where the reference sees the plate, and how many of them ``image``
    shades as another surface (off the reference by more than 5 %)."""
    ref = run.refs[1.0]
    plate = interior(ref) & hit_mask(ref, instance_index(run.scene, "/World/Plate"))
    error = np.max(np.abs(image[plate][:, :3] - ref.beauty[plate][:, :3]), axis=-1) / \
        np.max(ref.beauty[plate][:, :3], axis=-1)
    return plate, int(np.count_nonzero(error > 0.05))


def _depth_step_24_bit(run, plate: np.ndarray, near: float) -> float:
    """z^2 / (near 2^24): the 24-bit buffer's depth step at the plate's farthest pixel."""
    depth = np.full(CLIP_SIZE * CLIP_SIZE, np.nan)
    depth[run.refs[1.0].hits.pixels] = run.refs[1.0].hits.depth
    z = float(np.nanmax(depth.reshape(CLIP_SIZE, CLIP_SIZE)[plate]))
    return z * z / (near * 2 ** DEPTH_BITS)
