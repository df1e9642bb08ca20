"""Stress cases about where lights are and how strong: grazing, touching or inside geometry, at the
camera, and intensities over 16 orders of magnitude (scenes/stress/make_stress.py states each).

Every test first runs helpers.run_case (finite, energy-bounded, byte-identical EXRs, numbers
against the exact reference), then checks the case's own closed form.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import renderer
from helpers import (MISMATCH_LIMIT, aov, hit_mask, instance_index, interior, load_case, nonfinite,
                     record, render_frames, run_case)
from renderer.io.exr import read_exr
from renderer.scene.frame import frame_state
from make_stress import GRAZING_ZENITH, INTENSITIES, tag

ALBEDO = 0.5


def test_grazing_light_lights_the_ground_by_the_closed_form(gl_ctx, tmp_path, record_property):
    """Lit ground pixels: L = 0.5/pi * 3 * cos(89.9 deg) within 1 %; shadow AOV as the reference."""
    run = run_case("grazing_light", gl_ctx, tmp_path, record_property)
    ref, image = run.refs[1.0], run.frames[1.0]
    lit = interior(ref) & hit_mask(ref, instance_index(run.scene, "/World/Ground")) & \
        (ref.visibility["/World/Sun"] == 1.0)
    expected = ALBEDO / math.pi * 3.0 * math.cos(math.radians(GRAZING_ZENITH))
    error = float(np.max(np.abs(image[lit][:, :3] / expected - 1.0)))
    record(record_property, ground_pixels=int(lit.sum()), ground_error=error)
    assert lit.sum() > 2000 and error < 0.01
    assert run.numbers["mismatch[Sun]"] < MISMATCH_LIMIT


def test_grazing_light_leaves_no_acne_on_lit_surfaces(gl_ctx, tmp_path, record_property):
    """Every interior pixel (away from silhouettes and shadow edges) within 1 % of the reference."""
    run = run_case("grazing_light", gl_ctx, tmp_path, record_property)
    assert run.numbers["interior_error"] < 0.01


@pytest.mark.parametrize("name", ["light_1e-4_above", "light_on_surface"])
def test_light_touching_the_ground(gl_ctx, tmp_path, record_property, name):
    """Ground: L = 0.5/pi * J h / d^3 per pixel within 1 % (h = 1e-4 m; exactly 0 for h = 0); the
    cube's lit side as the reference within 0.1 %; shadow AOV as the reference except on the
    ground at h = 0, where N.L = 0 up to rounding on both sides (so whether it "reaches" is noise)."""
    run = run_case(name, gl_ctx, tmp_path, record_property)
    ref, image = run.refs[1.0], run.frames[1.0]
    light = frame_state(run.scene, 1.0).lights[0]
    h = float(np.asarray(light.transform)[1, 3])
    j = 1.0  # intensity 4, normalized: J = I/4
    ground = hit_mask(ref, instance_index(run.scene, "/World/Ground"))
    lit = interior(ref) & ground & ((ref.visibility["/World/Lamp"] == 1.0) | (h == 0.0))
    p = np.zeros((ref.hits.height * ref.hits.width, 3))
    p[ref.hits.pixels] = ref.hits.position
    p = p.reshape(ref.hits.height, ref.hits.width, 3)[lit]
    d = np.linalg.norm(p - np.asarray(light.transform)[:3, 3], axis=1)
    expected = ALBEDO / math.pi * j * h / d ** 3
    got = image[lit][:, 0]
    ground_error = float(np.max(np.abs(got - expected) / np.maximum(expected, 1e-30))) if h > 0 else \
        float(np.max(np.abs(got)))
    box = interior(ref) & hit_mask(ref, instance_index(run.scene, "/World/Box"))
    box_error = float(np.max(np.abs(image[box][:, :3] - ref.beauty[box][:, :3]))) / float(np.max(ref.beauty[box]))
    exclude = ground if h == 0.0 else None
    mismatch = run.mismatch(1.0, "/World/Lamp", exclude)
    peak_bound = ALBEDO / math.pi * j / h ** 2 if h > 0 else math.inf
    record(record_property, height=h, ground_error=ground_error, box_error=box_error, shadow_mismatch=mismatch.fraction,
           ground_peak=float(got.max()), ground_peak_bound=peak_bound)
    assert lit.sum() > 1000 and box.sum() > 30
    assert (ground_error < 0.01) if h > 0 else (ground_error == 0.0)
    assert float(got.max()) <= peak_bound
    assert box_error < 1e-3
    assert mismatch.fraction < MISMATCH_LIMIT and (mismatch.shadowed > 20 or h == 0.0), mismatch


def test_light_inside_a_closed_box_lights_nothing(gl_ctx, tmp_path, record_property):
    """The image is exactly 0 (so is the reference's); the ground the light reaches is in shadow."""
    run = run_case("light_in_box", gl_ctx, tmp_path, record_property)
    ref, image = run.refs[1.0], run.frames[1.0]
    reached = ~np.isnan(ref.visibility["/World/Lamp"])
    shadow = image[..., 4][reached]
    record(record_property, peak=float(np.max(image[..., :3])), reached=int(reached.sum()),
           lit_in_aov=int(np.count_nonzero(shadow)))
    assert np.all(image[..., :3] == 0.0) and np.all(ref.beauty[..., :3] == 0.0)
    assert reached.sum() > 1000 and np.all(shadow == 0.0)


def test_lights_at_the_camera_leave_no_visible_shadow(gl_ctx, tmp_path, record_property):
    """Each surface the camera sees, the lights at the eye see too: AOV 1 wherever the reference
    reaches (interior pixels), the image as the reference within 0.1 % there."""
    run = run_case("light_at_camera", gl_ctx, tmp_path, record_property)
    ref, image = run.refs[1.0], run.frames[1.0]
    counts = {}
    for s in run.renderer.plan.shadowed:
        truth = ref.visibility[s.path]
        use = interior(ref) & ~np.isnan(truth)
        assert np.all(truth[use] == 1.0)
        counts[s.path] = (int(use.sum()), int(np.count_nonzero(aov(run.renderer, image, s.path)[use] < 1.0)))
    record(record_property, **{f"shadowed_pixels[{p.rsplit('/', 1)[-1]}]": c[1] for p, c in counts.items()})
    assert all(n > 1500 and bad == 0 for n, bad in counts.values()), counts
    assert run.numbers["interior_error"] < 1e-3


@pytest.mark.parametrize("intensity", INTENSITIES, ids=tag)
def test_intensity_scales_the_image_linearly(gl_ctx, tmp_path, record_property, intensity):
    """In float32 the image is intensity x the intensity-1 image within 1e-5 relative, the shadow
    AOV identical (float EXRs: half cannot hold the range, see the next test)."""
    run = run_case(f"intensity_{tag(intensity)}", gl_ctx, tmp_path, record_property, half=False)
    _, unit = render_frames(load_case("intensity_1"), gl_ctx, [1.0])
    image, base = run.frames[1.0], unit[1.0]
    lit = base[..., :3] > 0.0
    ratio = image[..., :3][lit] / (intensity * base[..., :3][lit])
    deviation = float(np.max(np.abs(ratio - 1.0)))
    record(record_property, linearity_error=deviation, peak=float(image[..., :3].max()))
    assert lit.sum() > 5000 and deviation < 1e-5
    assert np.all(image[..., :3][~lit] == 0.0) and np.array_equal(image[..., 4:], base[..., 4:])


HALF_MAX, HALF_MIN_NORMAL, HALF_ULP = 65504.0, 2.0 ** -14, 2.0 ** -11


@pytest.mark.parametrize("intensity", INTENSITIES, ids=tag)
def test_half_exr_holds_the_rendered_values(gl_ctx, tmp_path, record_property, intensity):
    """The default (half) EXR holds every rendered value as half can: finite, within half's
    rounding (2^-11 relative from 2^-14 up, 2^-25 absolute below, where values go subnormal or 0).
    A frame with values beyond half's 65504 is written as 32-bit float instead (stated as a
    warning by ``luces render``), so it stays finite and exact."""
    scene = load_case(f"intensity_{tag(intensity)}")
    renderer.render(scene, [1.0], str(tmp_path / "f.####.exr"), width=64, height=64)
    stored, spec = read_exr(tmp_path / "f.0001.exr")
    assert (spec.format == "float") == bool(np.abs(stored).max() > HALF_MAX)
    _, frames = render_frames(scene, gl_ctx, [1.0])
    exact = frames[1.0][..., :4]
    rgb = stored[..., :3]
    normal = np.abs(exact) >= HALF_MIN_NORMAL
    with np.errstate(invalid="ignore"):
        rel = np.where(normal, np.abs(stored - exact) / np.where(normal, np.abs(exact), 1.0), 0.0)
    flushed = int(np.count_nonzero((stored == 0.0) & (exact != 0.0)))
    record(record_property, case=scene.source.rsplit("/", 1)[-1].removesuffix(".usda"),
           exr_inf=int(np.count_nonzero(np.isinf(rgb))), exr_max=float(np.nanmax(rgb)),
           flushed_to_zero=flushed, nonzero=int(np.count_nonzero(exact)))
    assert nonfinite(stored) == 0, f"{nonfinite(stored)} inf/NaN values (float peak {exact.max():.4g} > {HALF_MAX})"
    assert np.all(rel <= HALF_ULP) and np.all(np.abs(stored - exact)[~normal] <= 2.0 ** -25)
