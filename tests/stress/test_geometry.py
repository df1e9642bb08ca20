"""Stress cases about geometry: degenerate and sliver triangles, bad normals, non-uniform, negative
and zero scales, and a camera inside closed geometry."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import MISMATCH_LIMIT, hit_mask, instance_index, interior, record, run_case, scene_file
from renderer.cli import main
from renderer.errors import SceneError
from renderer.io.usd import load_usd
from renderer.scene.frame import frame_state

ALBEDO = 0.5


def _positions(ref) -> np.ndarray:
    """(H, W, 3) world position of each pixel's reference hit (0 where none)."""
    p = np.zeros((ref.hits.height * ref.hits.width, 3))
    p[ref.hits.pixels] = ref.hits.position
    return p.reshape(ref.hits.height, ref.hits.width, 3)


def test_sliver_and_zero_area_triangles(gl_ctx, tmp_path, record_property):
    """The 3 zero-area triangles are dropped with a warning; the sliver ground is the plane's
    closed form L = 0.5/pi * J cos/d^2 within 1 % on lit interior pixels, with no holes (every
    pixel the reference lights is lit)."""
    run = run_case("degenerate_triangles", gl_ctx, tmp_path, record_property)
    ref, image = run.refs[1.0], run.frames[1.0]
    light = frame_state(run.scene, 1.0).lights[0]
    lit = hit_mask(ref, instance_index(run.scene, "/World/Ground")) & (ref.visibility["/World/Lamp"] == 1.0)
    to_light = np.asarray(light.transform)[:3, 3] - _positions(ref)[lit]
    d = np.linalg.norm(to_light, axis=1)
    expected = ALBEDO / math.pi * 2.0 * (to_light[:, 1] / d) / d ** 2  # J = 8/4
    got = image[lit][:, 0]
    use = interior(ref)[lit]
    error = float(np.max(np.abs(got[use] / expected[use] - 1.0)))
    holes = int(np.count_nonzero(got == 0.0))
    record(record_property, lit_pixels=int(lit.sum()), plane_error=error, holes=holes)
    assert any("dropped 3 degenerate" in w for w in run.scene.warnings), run.scene.warnings
    assert use.sum() > 2000 and error < 0.01 and holes == 0


def test_a_mesh_of_only_zero_area_triangles_is_a_scene_error(tmp_path, capsys, record_property):
    """Loading raises SceneError naming the file; ``luces render`` prints one line and exits 1."""
    path = scene_file("zero_area_only")
    with pytest.raises(SceneError) as info:
        load_usd(path)
    code = main(["render", str(path), "-o", str(tmp_path / "f.####.exr"), "--width", "16", "--height", "16",
                 "--quiet"])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    record(record_property, case="zero_area_only", exit_code=code, message=str(info.value))
    assert info.value.file == str(path) and "no renderable geometry" in info.value.message and info.value.hint
    assert code == 1 and len(lines) == 1 and "Traceback" not in err and path.name in lines[0]
    assert not list(tmp_path.glob("*.exr"))


def test_zero_length_and_flipped_normals(gl_ctx, tmp_path, record_property):
    """Zero-length normals are repaired (warning) and the quad is the reference within 1e-5 of the
    peak; the flipped quad is exactly 0 in both."""
    run = run_case("normals_zero_flipped", gl_ctx, tmp_path, record_property, size=65)
    ref, image = run.refs[1.0], run.frames[1.0]
    peak = float(np.max(ref.beauty[..., :3]))
    repaired = hit_mask(ref, instance_index(run.scene, "/World/ZeroLength"))
    flipped = hit_mask(ref, instance_index(run.scene, "/World/Flipped"))
    error = float(np.max(np.abs(image[repaired][:, :3] - ref.beauty[repaired][:, :3]))) / peak
    record(record_property, repaired_error=error, flipped_peak=float(np.max(image[flipped][:, :3])))
    assert any("zero-length normals" in w for w in run.scene.warnings), run.scene.warnings
    assert repaired.sum() > 200 and error < 1e-5
    assert flipped.sum() > 200 and np.all(image[flipped][:, :3] == 0.0) and np.all(ref.beauty[flipped][:, :3] == 0.0)


def test_normals_that_cancel_fall_back_to_the_geometric_normal(gl_ctx, tmp_path, record_property):
    """The quad whose vertex normals are +Y on one side and -Y on the other: the reference within
    1e-5 of the peak at every pixel, its zero-normal centre line included."""
    run = run_case("normals_zero_flipped", gl_ctx, tmp_path, record_property, size=65)
    ref, image = run.refs[1.0], run.frames[1.0]
    quad = hit_mask(ref, instance_index(run.scene, "/World/SignChange"))
    error = np.max(np.abs(image[..., :3] - ref.beauty[..., :3]), axis=-1) / float(np.max(ref.beauty[..., :3]))
    record(record_property, sign_change_error=float(error[quad].max()),
           pixels_off=int(np.count_nonzero(quad & (error > 1e-5))))
    assert quad.sum() > 200 and float(error[quad].max()) < 1e-5


SCALED = ["/World/NonUniform", "/World/Squashed", "/World/Mirrored", "/World/Inverted"]


def test_non_uniform_mirrored_and_inverted_scales_shade_as_the_reference(gl_ctx, tmp_path, record_property):
    """On the scaled instances' interior pixels: the reference within 2e-3 of the peak, and each
    light's shadow AOV as the reference (< 0.5 % mismatch). Not closer, for two stated reasons:
    under a non-uniform scale the shader interpolates the vertex normals after the normal matrix
    and normalises per pixel, the reference normalises each vertex's world normal first (up to 7e-4
    of the peak on the squashed sphere), and PCF grazes a few texels of partial shadow (1.4e-3)."""
    run = run_case("transforms", gl_ctx, tmp_path, record_property, size=96)
    ref, image = run.refs[1.0], run.frames[1.0]
    objects = np.any([hit_mask(ref, instance_index(run.scene, p)) for p in SCALED], axis=0)
    use = objects & interior(ref)
    error = float(np.max(np.abs(image[use][:, :3] - ref.beauty[use][:, :3]))) / float(np.max(ref.beauty[..., :3]))
    mismatches = {p: run.mismatch(1.0, p, ~objects).fraction for p in ("/World/Lamp", "/World/Sun")}
    record(record_property, object_pixels=int(use.sum()), object_error=error,
           **{f"object_mismatch[{p.rsplit('/', 1)[-1]}]": m for p, m in mismatches.items()})
    assert all(hit_mask(ref, instance_index(run.scene, p)).sum() > 50 for p in SCALED)
    assert error < 2e-3 and all(m < MISMATCH_LIMIT for m in mismatches.values()), mismatches


def test_zero_scale_instances_cast_no_shadow(gl_ctx, tmp_path, record_property):
    """The whole image's shadow AOVs as the reference, the ground under the zero-scale sphere included."""
    run = run_case("transforms", gl_ctx, tmp_path, record_property, size=96)
    assert all(run.numbers[k] < MISMATCH_LIMIT for k in run.numbers if k.startswith("mismatch[")), run.numbers


def test_camera_inside_a_single_sided_box_sees_out(gl_ctx, tmp_path, record_property):
    """Every face is culled from inside: the ground outside, lit and shadowed, as the reference
    (interior pixels within 1e-4 of the peak, AOV mismatch < 0.5 %)."""
    run = run_case("camera_inside_shell", gl_ctx, tmp_path, record_property)
    ref = run.refs[1.0]
    assert hit_mask(ref, instance_index(run.scene, "/World/Room")).sum() == 0
    assert interior(ref).sum() > 2000 and run.numbers["interior_error"] < 1e-4
    assert run.numbers["mismatch[Sun]"] < MISMATCH_LIMIT


def _inside_edge_distance(run, positions: np.ndarray) -> np.ndarray:
    """Distance of points inside the room's box to its nearest inside edge (where two faces meet)."""
    index = instance_index(run.scene, "/World/Room")
    lo, hi = run.scene.meshes[run.scene.instances[index].mesh].bounds
    m = np.asarray(frame_state(run.scene, 1.0).instances[index].transform, dtype=np.float64)
    lo, hi = m[:3, :3] @ lo + m[:3, 3], m[:3, :3] @ hi + m[:3, 3]  # translation and positive scale
    to_faces = np.sort(np.abs(np.concatenate([positions - lo, hi - positions], axis=-1)), axis=-1)
    return to_faces[..., 1]  # the nearest face is the one the point lies on


def _lit_band(run, image: np.ndarray) -> tuple[int, float]:
    """(lit pixels, farthest lit pixel from an inside edge in shadow texels of the sun: of the
    cascade each pixel is shaded from, where the plan splits the sun's shadow)."""
    lit = np.max(image[..., :3], axis=-1) > 0.0
    sun = run.renderer.plan.shadowed[0]
    views = run.renderer.plan.frames[0].views[sun.index]
    positions = _positions(run.refs[1.0])[lit]
    depth = positions @ run.renderer.shadow_pass.atlas.view_plane[:3] + run.renderer.shadow_pass.atlas.view_plane[3]
    texel = np.array([views[0].texel_world])
    if len(views) > 1:
        texel = np.array([v.texel_world for v in views])[np.searchsorted([v.split for v in views], depth)]
    texels = _inside_edge_distance(run, positions) / texel
    return int(lit.sum()), float(texels.max(initial=0.0))


def test_camera_inside_a_double_sided_box_sees_only_shadow(gl_ctx, tmp_path, record_property):
    """Closed double-sided box under the sun: the reference's inside is exactly 0. The shadow map's
    agrees by the shadow metric (< 0.5 %), and its light reaches no farther than 1.2 texels from an
    inside edge: the 2 x 2 texels of a PCF tap on the floor next to a sun-side wall straddle the
    box's silhouette in the map (the ground far below lies beyond it), which a floor point closer
    than one texel of the map, 1 / cos 30 deg = 1.15 texels on the floor, sees. Everywhere else the
    image is exactly 0. The band is measured in texels of the cascade each lit pixel is shaded
    from (the plan splits this sun's shadow); contact shadows close it (tests/test_contact.py)."""
    run = run_case("camera_inside_room", gl_ctx, tmp_path, record_property)
    image, ref = run.frames[1.0], run.refs[1.0]
    assert np.all(ref.beauty[..., :3] == 0.0)
    lit, band = _lit_band(run, image)
    unclamped = run_case("camera_inside_room", gl_ctx, tmp_path / "unclamped", lambda *_: None,
                         shadow_slope_clamp=False)
    lit_unclamped, band_unclamped = _lit_band(unclamped, unclamped.frames[1.0])
    record(record_property, lit_pixels=lit, lit_fraction=lit / image[..., 0].size, leak_band_texels=band,
           lit_pixels_unclamped=lit_unclamped, leak_band_texels_unclamped=band_unclamped)
    assert run.numbers["mismatch[Sun]"] < MISMATCH_LIMIT
    assert band < 1.2, f"light {band:.2f} texels from an inside edge ({lit} pixels lit)"
    # The plan splits this sun into cascades, whose texels near the camera are small enough that
    # the unclamped offset leaks no farther; with one map it leaks twice as far
    # (tests/test_shadows.py::test_no_shadow_slope_clamp_on_the_command_line). With contact shadows
    # the inside is exactly 0 (tests/test_contact.py).
    assert band_unclamped >= band and lit_unclamped >= lit
