"""Shadows of area lights (docs/radiometry.md, "Shadows of area lights"): the PCSS penumbra of
the light's map from its centre against the ray-cast reference's area sampling.

- The shader ball (scenes/shader_ball.usda, five 1 m and 1.2 m RectLights with PCSS) at 96x96:
  the beauty's relative RMSE with the lights' specular off (their diffuse is exact, so what is
  left is the shadows' error), the visibility's RMS error inside the reference's penumbrae and
  the visibility mismatch of tests/test_shadows.py.
- A straight penumbra: a plate's edge under a rect light, its visibility profile across the edge
  on the floor monotone (no saw-tooth: total variation within a few % of the rise) and as wide as
  the reference's, growing with the light's size.

The bounds are what the per-pixel-turned Vogel disks, the 64-texel kernel and the cube faces'
PCSS margin (shaders/filters/pcss.glsl, renderer/shadows/frusta.py) meet with room; the 16 fixed
Poisson taps clamped to 24 texels before them failed each (numbers in the docs).
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import box_mesh, camera, ground, light, material, mesh, write_stage
from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.reference import render as reference
from renderer.scene.camera import look_at
from renderer.scene.model import _const

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the metrics live with the benchmark that reports them
from benchmarks.shadow_quality import Mismatch, relative_rmse, visibility_mismatch  # noqa: E402

SAMPLES = 256  # reference strata per pixel: 16 x 16, noise well under the bounds below
BALL_SIZE = 96
PLATE_HEIGHT, LIGHT_HEIGHT = 0.5, 2.0


def rendered(scene, ctx, size: tuple[int, int]) -> tuple[Renderer, np.ndarray]:
    renderer = Renderer(scene, RenderSettings(width=size[0], height=size[1], aovs=("shadow",)), ctx=ctx,
                        frames=[1.0])
    return renderer, renderer.frame(1.0)


def penumbra_rms(visibility: np.ndarray, truth: np.ndarray) -> float:
    """RMS of the visibility error where the reference is strictly between 5% and 95% lit."""
    inside = ~np.isnan(truth) & (truth > 0.05) & (truth < 0.95)
    return float(np.sqrt(np.mean((visibility[inside] - truth[inside]) ** 2)))


@pytest.fixture(scope="module")
def shader_ball(gl_ctx):
    scene = load_usd(ROOT / "scenes" / "shader_ball.usda")
    for lamp in scene.lights:
        lamp.specular = _const(0.0)  # the diffuse of an area light is exact: the error left is the shadows'
    renderer, pixels = rendered(scene, gl_ctx, (BALL_SIZE, BALL_SIZE))
    return renderer, pixels, reference(scene, 1.0, BALL_SIZE, BALL_SIZE, area_samples=SAMPLES)


def test_the_shader_ball_casts_with_pcss_from_cube_maps(shader_ball):
    renderer, _, _ = shader_ball
    assert len(renderer.plan.shadowed) == 5
    assert all(s.filter == "pcss" and s.cube for s in renderer.plan.shadowed)


def test_shader_ball_against_the_area_sampled_reference(shader_ball):
    renderer, pixels, ref = shader_ball
    assert relative_rmse(pixels, ref.beauty) < 0.025  # measured 0.0224 (16 fixed Poisson taps, 24 texels: 0.0281)
    total = Mismatch(0, 0, 0)
    for k, s in enumerate(renderer.plan.shadowed):
        vis, truth = pixels[..., 4 + k], ref.visibility[s.path]
        assert penumbra_rms(vis, truth) < 0.15, s.path  # measured 0.111 .. 0.131 (before: 0.178 .. 0.197)
        total = total + visibility_mismatch(vis, truth)
    assert total.shadowed > 500
    assert total.fraction < 0.0085, total  # measured 0.67 % (before: 0.99 %)


def grain(visibility: np.ndarray, truth: np.ndarray) -> float:
    """RMS of the visibility less its 3 x 3 mean, where the reference is strictly between 5% and
    95% lit: the pixel-to-pixel noise a filter's taps leave in a penumbra."""
    inside = ~np.isnan(truth) & (truth > 0.05) & (truth < 0.95)
    padded, (h, w) = np.pad(visibility, 1, mode="edge"), visibility.shape
    mean = sum(padded[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)) / 9.0
    return float(np.sqrt(np.mean((visibility - mean)[inside] ** 2)))


def test_a_wider_pcss_kernel_takes_more_taps_and_leaves_less_grain(shader_ball, gl_ctx):
    """luces:shadow:kernel k gives PCSS k times its 16 search and 32 compare taps
    (shaders/filters/pcss.glsl): each light's penumbra is less grainy, and no further from the
    reference. Measured at k = 2: the grain 0.91 .. 0.95 of k = 1's."""
    _, pixels, ref = shader_ball
    scene = load_usd(ROOT / "scenes" / "shader_ball.usda")
    for lamp in scene.lights:
        lamp.specular = _const(0.0)
        lamp.shadow = replace(lamp.shadow, kernel=2)
    renderer, wide = rendered(scene, gl_ctx, (BALL_SIZE, BALL_SIZE))
    for k, s in enumerate(renderer.plan.shadowed):
        truth = ref.visibility[s.path]
        assert grain(wide[..., 4 + k], truth) < 0.98 * grain(pixels[..., 4 + k], truth), s.path
        assert penumbra_rms(wide[..., 4 + k], truth) <= penumbra_rms(pixels[..., 4 + k], truth), s.path
    assert relative_rmse(wide, ref.beauty) <= relative_rmse(pixels, ref.beauty)


def plate_stage(folder: Path, size: float, shadow_filter: str | None = "pcss") -> Path:
    """A floor, a 4 m plate at PLATE_HEIGHT over x < 0 and a ``size`` square rect light
    LIGHT_HEIGHT above the plate's edge facing down, its luces:shadow:filter ``shadow_filter``
    (None: not authored); the camera looks at the floor past the edge from +x, under the plate's
    height at the edge. The penumbra on the floor runs along z, its width
    size * PLATE_HEIGHT / (LIGHT_HEIGHT - PLATE_HEIGHT)."""
    points, counts, indices = box_mesh((-4.0, PLATE_HEIGHT, -3.0), (0.0, PLATE_HEIGHT + 0.02, 3.0))
    down = look_at((0.0, LIGHT_HEIGHT, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    return write_stage(folder, ground(), material(), mesh("/Plate", points, counts, indices),
                       camera(eye=(1.6, 1.3, 0.0), target=(0.0, 0.0, 0.0), focal=20.0),
                       light("RectLight", "/Lamp", down,
                             *([f'uniform token luces:shadow:filter = "{shadow_filter}"'] if shadow_filter else []),
                             width=size, height=size, intensity=3.0))


def profile(visibility: np.ndarray, ref, lo: float = -0.6, hi: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """The floor's visibility across the edge: per image row (the camera looks along -x, so a row
    is one x), the mean over the pixels within 0.2 m of z = 0, for the rows over [lo, hi] in x."""
    position = np.full((ref.hits.height * ref.hits.width, 3), np.nan)
    position[ref.hits.pixels] = ref.hits.position
    position = position.reshape(ref.hits.height, ref.hits.width, 3)
    use = (np.abs(position[..., 1]) < 1e-3) & (np.abs(position[..., 2]) < 0.2) & ~np.isnan(visibility)
    rows = np.flatnonzero(use.sum(axis=1) >= 4)
    x = np.array([position[r, use[r], 0].mean() for r in rows])
    v = np.array([visibility[r, use[r]].mean() for r in rows])
    order = np.argsort(x)
    keep = (x[order] >= lo) & (x[order] <= hi)
    return x[order][keep], v[order][keep]


def width_10_90(x: np.ndarray, v: np.ndarray) -> float:
    """Distance between where a rising profile first passes 10% and 90% of its rise."""
    lo, hi = v.min(), v.max()
    return float(x[np.argmax(v >= lo + 0.9 * (hi - lo))] - x[np.argmax(v >= lo + 0.1 * (hi - lo))])


@pytest.fixture(scope="module")
def plates(gl_ctx, tmp_path_factory):
    out = {}
    for size in (0.5, 1.0, 1.5):
        scene = load_usd(plate_stage(tmp_path_factory.mktemp(f"plate{size}"), size))
        _, pixels = rendered(scene, gl_ctx, (128, 128))
        ref = reference(scene, 1.0, 128, 128, area_samples=SAMPLES)
        out[size] = (profile(pixels[..., 4], ref), profile(ref.visibility["/Lamp"], ref))
    return out


@pytest.mark.parametrize("size", [0.5, 1.0, 1.5])
def test_a_straight_penumbra_is_smooth_and_monotone(plates, size):
    (x, ours), (_, truth) = plates[size]
    rise = ours.max() - ours.min()
    assert rise > 0.9 and truth.max() - truth.min() > 0.9
    variation = float(np.abs(np.diff(ours)).sum())
    assert variation < 1.03 * rise, (variation, rise)  # monotone: no saw-tooth steps back
    assert float(np.min(np.diff(ours))) > -0.02
    assert float(np.sqrt(np.mean((ours - truth) ** 2))) < 0.02  # measured 0.005 .. 0.007 (before: 0.026 .. 0.097)


def test_the_penumbra_widens_with_the_light_as_the_reference_does(plates):
    widths = {size: (width_10_90(x, ours), width_10_90(x, truth)) for size, ((x, ours), (_, truth)) in plates.items()}
    sizes = sorted(widths)
    for small, large in zip(sizes, sizes[1:]):
        assert widths[large][0] > 1.3 * widths[small][0], widths
    for size, (ours, truth) in widths.items():  # measured equal to a pixel row (before: 0.15 m for every size)
        assert abs(ours - truth) < 0.15 * truth + 0.01, (size, widths)


def test_supersampled_the_default_filter_draws_an_area_lights_penumbra(tmp_path, gl_ctx):
    """luces:shadow:filter "auto" (the default) draws an area light's shadow as PCSS in a
    supersampled frame (renderer/shadows/settings.py, drawn_filter), its taps shared by the
    pixel's samples: the 1 m light's penumbra profile as close to the reference's as 1x PCSS's
    (measured RMS 0.0061), where PCF's texel-sharp edge is a step (measured 0.147)."""
    ref = None
    errors = {}
    for label, authored in (("auto", None), ("pcf", "pcf")):
        (tmp_path / label).mkdir()
        scene = load_usd(plate_stage(tmp_path / label, 1.0, authored))
        ref = ref or reference(scene, 1.0, 128, 128, area_samples=SAMPLES)
        renderer = Renderer(scene, RenderSettings(width=128, height=128, aovs=("shadow",), supersample=2), ctx=gl_ctx,
                            frames=[1.0])
        (_, ours), (_, truth) = profile(renderer.frame(1.0)[..., 4], ref), profile(ref.visibility["/Lamp"], ref)
        assert renderer.plan.shadowed[0].filter == ("pcss" if label == "auto" else "pcf")
        errors[label] = float(np.sqrt(np.mean((ours - truth) ** 2)))
    assert errors["auto"] < 0.02 and errors["pcf"] > 5 * errors["auto"], errors


def test_supersamples_share_the_pcss_taps_and_leave_no_more_grain(shader_ball, gl_ctx):
    """At --supersample 2 each sample takes a quarter of PCSS's 16 + 32 taps (SHADOW_PCSS_SHARE),
    each turned by its own angle: a pixel averages 4 x 12 of them, and its penumbrae are no
    grainier than 1x's 48 (measured: 0.88 .. 0.91 of 1x's grain; penumbra RMS 0.120 .. 0.141)."""
    _, pixels, ref = shader_ball
    scene = load_usd(ROOT / "scenes" / "shader_ball.usda")
    for lamp in scene.lights:
        lamp.specular = _const(0.0)
    renderer = Renderer(scene, RenderSettings(width=BALL_SIZE, height=BALL_SIZE, aovs=("shadow",), supersample=2),
                        ctx=gl_ctx, frames=[1.0])
    shared = renderer.frame(1.0)
    assert renderer.plan.defines["SHADOW_PCSS_SHARE"] == 4
    ratios = []
    for k, s in enumerate(renderer.plan.shadowed):
        truth = ref.visibility[s.path]
        ratios.append(grain(shared[..., 4 + k], truth) / grain(pixels[..., 4 + k], truth))
        assert penumbra_rms(shared[..., 4 + k], truth) < 0.15, s.path
    assert max(ratios) < 1.0, ratios


def test_the_shader_balls_specular_against_the_area_sampled_reference(gl_ctx):
    """With the lights' specular on. The floor and backdrop (roughness 0.9, Blinn-Phong n ~ 1) see
    lights narrow against their lobe, where the Gaussian model alone gave 17% too little specular
    (beauty relative RMSE 0.191, mean 0.820 of the reference's); with the lobe at the emitter's
    centre blended in, 0.0200 and 0.998 (measured)."""
    scene = load_usd(ROOT / "scenes" / "shader_ball.usda")
    _, pixels = rendered(scene, gl_ctx, (BALL_SIZE, BALL_SIZE))
    ref = reference(scene, 1.0, BALL_SIZE, BALL_SIZE, area_samples=SAMPLES)
    assert relative_rmse(pixels, ref.beauty) < 0.025
    assert abs(pixels[..., :3].mean() / ref.beauty[..., :3].mean() - 1.0) < 0.01
