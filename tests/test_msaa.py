"""MSAA (renderer/gl/msaa.py): coverage at geometry edges against the analytic coverage of a lit
quad seen head-on, shading once per pixel (interiors equal the 1x render), edge samples taking the
shade of the pixel nearby that shows their surface, 8 samples in two passes where the GL allows 4,
the two resolves, the geometry AOV's front-most rule, the settings' checks and what the plan and
the EXRs say of it."""
from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest

from renderer.cli import main
from renderer.errors import RenderError, UsageError
from renderer.frame_loop import Renderer, RenderSettings, render_sequence
from renderer.gl.msaa import coverage_passes, msaa_limit, resolve_weights
from renderer.io.usd import load_usd
from renderer.plan import make_plan
from renderer.plan.antialiasing import target_bytes

from conftest import box_mesh, camera, light, material, mesh, translate, write_stage

SIZE = 64
# A convex quad in the plane z = 0, facing the camera on +Z, with edges at four different slopes.
QUAD = np.array([(-1.3, -0.9, 0.0), (1.1, -1.2, 0.0), (0.8, 1.0, 0.0), (-1.0, 1.3, 0.0)])
EYE_DISTANCE = 5.0


@pytest.fixture(scope="module")
def quad_stage(tmp_path_factory):
    folder = tmp_path_factory.mktemp("msaa")
    return write_stage(folder, material(diffuse=(0.8, 0.8, 0.8)),
                       mesh("/Quad", QUAD, [4], [0, 1, 2, 3]),
                       light("SphereLight", "/Lamp", translate((0.6, 0.4, 2.0)), intensity=30.0, radius=0.05, normalize=True),
                       camera(eye=(0.0, 0.0, EYE_DISTANCE), target=(0.0, 0.0, 0.0)))


def _render(stage, gl_ctx, **settings) -> tuple[np.ndarray, Renderer]:
    r = Renderer(load_usd(stage), RenderSettings(SIZE, SIZE, half=False, **settings), ctx=gl_ctx)
    return r.frame(1.0), r


def _quad_in_pixels(r: Renderer) -> np.ndarray:
    """The quad's corners in pixel units from the image's lower left (x right, y up)."""
    clip = r.main_pass.view_projection @ np.c_[QUAD, np.ones(4)].T
    ndc = clip[:2] / clip[3]
    return ((ndc + 1.0) / 2.0 * SIZE).T


def _sample_points(r: Renderer) -> np.ndarray:
    """(H, W, samples, 2) where the GL puts each pixel's samples, in the units of ``_quad_in_pixels``."""
    positions = r.main_pass.msaa.positions
    cols, rows = np.meshgrid(np.arange(SIZE), np.arange(SIZE)[::-1])  # rows counted from the bottom, top first
    return np.stack([cols[..., None] + positions[:, 0], rows[..., None] + positions[:, 1]], axis=-1)


def _inside(poly: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which ``points`` (..., 2) lie inside the counter-clockwise convex polygon ``poly``."""
    inside = np.ones(points.shape[:-1], dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        inside &= (b[0] - a[0]) * (points[..., 1] - a[1]) - (b[1] - a[1]) * (points[..., 0] - a[0]) > 0
    return inside


def _area_coverage(poly: np.ndarray) -> np.ndarray:
    """(H, W) exact share of each pixel's area inside the polygon, top row first (Sutherland-Hodgman)."""
    out = np.zeros((SIZE, SIZE))
    for row in range(SIZE):
        for col in range(SIZE):
            shape = [np.array(p, float) for p in ((col, row), (col + 1, row), (col + 1, row + 1), (col, row + 1))]
            for a, b in zip(poly, np.roll(poly, -1, axis=0)):
                side = [(b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) for p in shape]
                clipped = []
                for i, p in enumerate(shape):
                    q, sp, sq = shape[(i + 1) % len(shape)], side[i], side[(i + 1) % len(shape)]
                    if sp >= 0:
                        clipped.append(p)
                    if (sp >= 0) != (sq >= 0):
                        clipped.append(p + (q - p) * sp / (sp - sq))
                shape = clipped
                if not shape:
                    break
            if len(shape) >= 3:
                x, y = np.array(shape).T
                out[SIZE - 1 - row, col] = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return out


def test_msaa_4_gives_the_sample_coverage_at_edges_and_1x_only_0_or_1(quad_stage, gl_ctx):
    one, r1 = _render(quad_stage, gl_ctx)
    four, r4 = _render(quad_stage, gl_ctx, msaa=4)
    poly = _quad_in_pixels(r4)
    area = _area_coverage(poly)
    positions = r4.main_pass.msaa.positions
    assert positions.shape == (4, 2) and np.all((positions > 0) & (positions < 1))
    expected = _inside(poly, _sample_points(r4)).mean(axis=-1)
    edge = (area > 0) & (area < 1)
    assert edge.sum() > 60  # the quad's outline crosses many pixels
    assert set(np.unique(one[..., 3])) <= {0.0, 1.0}
    assert np.allclose(four[..., 3], expected, atol=1e-6)  # alpha is the share of covered samples
    assert set(np.round(np.unique(four[edge, 3]) * 4, 6)) >= {1.0, 2.0, 3.0}
    assert np.abs(four[..., 3] - area).max() <= 0.25 + 0.15
    err_one, err_four = np.abs(one[edge, 3] - area[edge]).mean(), np.abs(four[edge, 3] - area[edge]).mean()
    assert err_four < 0.4 * err_one
    r1.release()
    r4.release()


def test_interior_pixels_are_shaded_once_as_at_1x(quad_stage, gl_ctx):
    one, r1 = _render(quad_stage, gl_ctx)
    four, r4 = _render(quad_stage, gl_ctx, msaa=4)
    covered = four[..., 3] == 1.0
    assert covered.sum() > 300
    lit = one[covered, :3]
    assert np.ptp(lit[:, 0]) > 0.05 * lit[:, 0].max()  # the point light shades a gradient: a real comparison
    np.testing.assert_allclose(four[covered, :3], lit, rtol=1e-5, atol=1e-7)
    # an edge pixel is its covered samples' share of the one shaded value (black elsewhere)
    partial = (four[..., 3] > 0) & (four[..., 3] < 1) & (one[..., 3] == 1)
    ratio = four[partial, 0] / one[partial, 0]
    np.testing.assert_allclose(ratio, four[partial, 3], rtol=1e-4)
    r1.release()
    r4.release()


def test_blackman_harris_differs_from_box_only_at_edges(quad_stage, gl_ctx):
    box, r_box = _render(quad_stage, gl_ctx, msaa=4)
    bh, r_bh = _render(quad_stage, gl_ctx, msaa=4, msaa_filter="blackman-harris")
    alpha = box[..., 3]
    partial = (alpha > 0) & (alpha < 1)
    near_edge = np.zeros_like(partial)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near_edge |= np.roll(np.roll(partial, dy, axis=0), dx, axis=1)
    far = ~near_edge
    scale = box[..., :3].max()
    assert np.abs(bh[far, :3] - box[far, :3]).max() < 2e-3 * scale  # only the shading's curvature is left
    assert np.abs(bh[near_edge, 3] - box[near_edge, 3]).max() > 0.02
    assert np.sum(bh[..., 3]) == pytest.approx(np.sum(box[..., 3]), rel=0.01)  # the weights keep the energy
    weights = resolve_weights(r_bh.main_pass.msaa.positions)
    assert weights.sum() == pytest.approx(1.0) and weights[4].sum() > 0.5  # the pixel's own samples weigh most
    r_box.release()
    r_bh.release()


def test_depth_and_normal_aovs_take_the_front_most_sample_not_the_mean(tmp_path, gl_ctx):
    """The quad 5 m away before a backdrop 8 m away: an edge pixel's Z is 5, never a mix of 5 and 8."""
    backdrop = np.array([(-9.0, -9.0, -3.0), (9.0, -9.0, -3.0), (9.0, 9.0, -3.0), (-9.0, 9.0, -3.0)])
    stage = write_stage(tmp_path, material(), mesh("/Quad", QUAD, [4], [0, 1, 2, 3]),
                        mesh("/Backdrop", backdrop, [4], [0, 1, 2, 3]),
                        light("DistantLight", "/Sun", None, intensity=1.0),
                        camera(eye=(0.0, 0.0, EYE_DISTANCE), target=(0.0, 0.0, 0.0)))
    four, r = _render(stage, gl_ctx, msaa=4, aovs=("Z", "N"))
    one, r1 = _render(stage, gl_ctx, aovs=("Z", "N"))
    names = r.channel_names()
    z = four[..., names.index("Z")]
    normal = four[..., [names.index(c) for c in ("N.X", "N.Y", "N.Z")]]
    assert np.all(four[..., 3] == 1.0)  # the backdrop fills the frame
    front = _inside(_quad_in_pixels(r), _sample_points(r)).any(axis=-1)  # pixels with a sample on the quad
    mixed = front & ~_inside(_quad_in_pixels(r), _sample_points(r)).all(axis=-1)
    assert mixed.sum() > 60
    np.testing.assert_allclose(z[front], EYE_DISTANCE, rtol=1e-5)
    np.testing.assert_allclose(z[~front], EYE_DISTANCE + 3.0, rtol=1e-5)
    np.testing.assert_allclose(normal.reshape(-1, 3), np.broadcast_to([0.0, 0.0, 1.0], (SIZE * SIZE, 3)), atol=1e-5)
    assert set(np.round(np.unique(one[..., names.index("Z")]), 4)) == {5.0, 8.0}  # as at 1x: no value between
    r.release()
    r1.release()


def test_settings_reject_other_sample_counts_and_filters():
    with pytest.raises(UsageError, match="msaa 3 is not one of 1, 4, 8"):
        RenderSettings(64, 64, msaa=3).validate()
    with pytest.raises(UsageError, match="msaa filter 'gauss'"):
        RenderSettings(64, 64, msaa=4, msaa_filter="gauss").validate()


def test_cli_msaa_3_is_a_usage_error(quad_stage, tmp_path, capsys):
    code = main(["render", str(quad_stage), "--msaa", "3", "-o", str(tmp_path / "f.####.exr"), "--frames", "1",
                 "--width", "16", "--height", "16", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "msaa 3 is not one of 1, 4, 8" in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.exr"))


def test_msaa_8_gives_eight_coverage_levels_where_the_gl_allows_four(quad_stage, gl_ctx):
    """Where the GL multisamples 4 times, --msaa 8 is two coverage passes of 4 with the camera
    shifted by -1/16 and +1/16 of a pixel: eight distinct sample rows and columns."""
    most, _ = msaa_limit(gl_ctx)
    eight, r8 = _render(quad_stage, gl_ctx, msaa=8)
    four, r4 = _render(quad_stage, gl_ctx, msaa=4)
    msaa = r8.main_pass.msaa
    assert len(msaa.offsets) == (1 if most >= 8 else 2) and msaa.positions.shape == (8, 2)
    assert np.all((msaa.positions >= 0) & (msaa.positions < 1))
    if len(msaa.offsets) == 2:
        assert len(np.unique(np.round(msaa.positions[:, 0] * 16))) == 8
        assert len(np.unique(np.round(msaa.positions[:, 1] * 16))) == 8
    poly = _quad_in_pixels(r8)
    area = _area_coverage(poly)
    edge = (area > 0) & (area < 1)
    assert np.allclose(eight[..., 3], _inside(poly, _sample_points(r8)).mean(axis=-1), atol=1e-6)
    assert len(set(np.round(np.unique(eight[edge, 3]) * 8, 6))) >= 6
    err_four, err_eight = (np.abs(x[edge, 3] - area[edge]).mean() for x in (four, eight))
    assert err_eight < 0.8 * err_four
    r8.release()
    r4.release()


def test_more_samples_than_two_passes_give_name_the_limit():
    assert coverage_passes(4, 4, "GL_MAX_SAMPLES", "a GL") == 1
    assert coverage_passes(8, 4, "GL_MAX_SAMPLES", "a GL") == 2
    with pytest.raises(RenderError, match="--msaa 8 exceeds this GL's GL_MAX_SAMPLES of 2 \\(a GL\\)") as caught:
        coverage_passes(8, 2, "GL_MAX_SAMPLES", "a GL")
    assert caught.value.hint == "use --msaa 4"


def test_an_edge_sample_takes_the_shade_of_the_pixel_nearby_that_shows_its_surface(quad_stage, gl_ctx):
    """A pixel whose centre misses the quad but whose samples hit it shows the quad as the
    neighbouring pixel shaded it (the point light's gradient is smooth over a pixel), in the share
    its covered samples give."""
    one, r1 = _render(quad_stage, gl_ctx)
    four, r4 = _render(quad_stage, gl_ctx, msaa=4)
    outside = (one[..., 3] == 0) & (four[..., 3] > 0)
    assert outside.sum() > 20
    colour = four[outside, 0] / four[outside, 3]  # the covered samples' mean shade
    assert colour.min() > 0.05 * one[..., 0].max()
    for (y, x), c in zip(zip(*np.nonzero(outside)), colour):
        window = one[max(y - 1, 0):y + 2, max(x - 1, 0):x + 2]
        shown = window[window[..., 3] == 1.0, 0]  # the quad's pixels around it, as 1x shaded them
        assert shown.min() * (1 - 1e-5) <= c <= shown.max() * (1 + 1e-5)
    r1.release()
    r4.release()


def _turned(about_y: float, about_x: float) -> np.ndarray:
    """A rotation by ``about_x`` degrees about X, then ``about_y`` about Y (column vectors)."""
    y, x = np.radians(about_y), np.radians(about_x)
    m = np.eye(4)
    m[:3, :3] = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]]) @ \
        np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    return m


def test_a_crease_inside_one_mesh_is_smoothed_too(tmp_path, gl_ctx):
    """A cube turned to show three faces, lit from one side: along its creases the samples of each
    face find that face's pixels by their normals (depth alone cannot tell them apart there), so
    MSAA 4 comes much nearer a 4x4 supersampled render than 1x does."""
    points, counts, indices = box_mesh((-0.8, -0.8, -0.8), (0.8, 0.8, 0.8))
    stage = write_stage(tmp_path, material(diffuse=(0.8, 0.8, 0.8)),
                        mesh("/Cube", points @ _turned(40.0, 25.0)[:3, :3].T, counts, indices),
                        light("DistantLight", "/Sun", _turned(50.0, -30.0), intensity=2.0, normalize=True),
                        camera(eye=(0.0, 0.0, EYE_DISTANCE), target=(0.0, 0.0, 0.0)))
    one, r1 = _render(stage, gl_ctx)
    four, r4 = _render(stage, gl_ctx, msaa=4)
    fine, r16 = _render(stage, gl_ctx, supersample=4)
    inside = np.ones((SIZE, SIZE), dtype=bool)  # pixels whose whole 3x3 neighbourhood is on the cube at 1x
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inside &= np.roll(np.roll(one[..., 3] == 1.0, dy, axis=0), dx, axis=1)
    spread = np.zeros((SIZE, SIZE))
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            spread = np.maximum(spread, np.abs(np.roll(np.roll(one[..., 0], dy, axis=0), dx, axis=1) - one[..., 0]))
    crease = inside & (spread > 0.1 * one[..., 0].max())  # two faces of different brightness meet here
    assert crease.sum() > 40
    err_one, err_four = (np.abs(x[crease, 0] - fine[crease, 0]).mean() for x in (one, four))
    assert err_four < 0.5 * err_one
    faces = np.unique(np.round(one[inside & ~crease, 0], 3))
    assert len(faces) >= 3  # three faces, three brightnesses
    for r in (r1, r4, r16):
        r.release()


def test_exr_records_the_msaa_settings(quad_stage, gl_ctx, tmp_path):
    settings = RenderSettings(SIZE, SIZE, msaa=4, msaa_filter="blackman-harris")
    result = render_sequence(load_usd(quad_stage), [1.0], str(tmp_path / "f.####.exr"), settings,
                             show_progress=False, ctx=gl_ctx)
    spec = oiio.ImageInput.open(str(result.files[0])).spec()
    recorded = json.loads(spec.getattribute("luces:settings"))
    assert recorded["msaa"] == 4 and recorded["msaa_filter"] == "blackman-harris"


def test_the_plan_counts_the_samples_and_their_memory(quad_stage):
    scene = load_usd(quad_stage)
    for supersample, msaa in ((1, 1), (1, 4), (2, 4)):
        settings = RenderSettings(SIZE, SIZE, supersample=supersample, msaa=msaa)
        plan = make_plan(scene, [1.0], settings.plan_settings(), scene.camera(None))
        aa = plan.antialiasing
        assert aa["coverage_samples_per_pixel"] == supersample ** 2 * msaa
        assert aa["shaded_samples_per_pixel"] == supersample ** 2
        targets = plan.variant.color_targets
        assert targets == (2 if msaa > 1 else 1)  # MSAA's resolve matches samples against N and Z
        coverage = msaa * (4 + 4) + 16 * targets if msaa > 1 else 0  # key and depth a sample, the resolved
        expected = SIZE * SIZE * supersample ** 2 * (16 * targets + 4 + coverage)
        assert aa["target_bytes"] == plan.memory["framebuffer"] == expected == target_bytes(
            SIZE, SIZE, targets, supersample, msaa)


def test_inspect_and_a_render_job_carry_msaa(quad_stage, tmp_path, capsys):
    job = tmp_path / "job.json"
    job.write_text(json.dumps({"version": 1, "scene": str(quad_stage),
                               "render": {"msaa": 4, "msaa_filter": "blackman-harris"}}))
    assert main(["inspect", str(job), "--json"]) == 0
    aa = json.loads(capsys.readouterr().out)["antialiasing"]
    assert aa["msaa"] == 4 and aa["msaa_filter"] == "blackman-harris" and aa["coverage_samples_per_pixel"] == 4
    assert main(["inspect", str(quad_stage), "--msaa", "4"]) == 0
    out = capsys.readouterr().out
    assert "MSAA 4x (box resolve)" in out and "4 coverage samples per pixel" in out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"version": 1, "scene": str(quad_stage), "render": {"msaa": 3}}))
    assert main(["validate", str(bad)]) == 1
    assert "render/msaa: 3 is not one of 1, 4, 8" in capsys.readouterr().out


def test_msaa_composes_with_supersampling(quad_stage, gl_ctx):
    both, r = _render(quad_stage, gl_ctx, msaa=4, supersample=2)
    area = _area_coverage(_quad_in_pixels(r))
    edge = (area > 0) & (area < 1)
    assert len(np.unique(both[edge, 3])) > 8  # 16 coverage samples a pixel
    assert np.abs(both[edge, 3] - area[edge]).mean() < 0.05
    r.release()


def test_quality_offers_msaa_and_its_override_layer_carries_it(quad_stage, tmp_path):
    from renderer.io.usd_overrides import override_layer
    from renderer.tools.quality import default_sweep

    scene = load_usd(quad_stage)
    rows = [s for s in default_sweep(scene) if s.msaa > 1]
    assert rows and rows[0].render_settings(SIZE, SIZE, None).msaa == 4
    layer = tmp_path / "overrides.usda"
    layer.write_text(override_layer(scene, str(quad_stage), {"resolution": 1024}, 1, msaa=4))
    assert load_usd(layer).render_defaults["msaa"] == 4
