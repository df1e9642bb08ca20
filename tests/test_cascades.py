"""Cascaded shadow maps for distant lights (issue 20), against the exact reference (renderer/reference/).

The stage: a sun over a 100 m ground seen from 2 m up. One map over all of it has texels of
13 cm; posts 10 cm wide (or as wide, on screen, farther away) cast shadows towards the camera,
whose side edges run down the image, so each row of a shadow has a left and a right edge whose
sub-pixel position (the shadowed fraction summed from the shadow's middle) is compared.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import attr, box_mesh, ground, light, material, mesh, prim, write_stage, xform
from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.plan import PlanSettings, make_plan
from renderer.plan.report import plan_report
from renderer.reference import render as reference
from renderer.scene.camera import look_at

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_shadows import aov, floor_hits, grazing, sun  # noqa: E402

SIZE = 256
EYE, TARGET = np.array([0.0, 2.0, 0.0]), np.array([0.3, 0.0, -3.5])
TO_SUN = grazing(55.0, 80.0)  # in front of the camera and high: shadows run towards it
HIGH, HIGH_TARGET = np.array([0.0, 8.0, 0.0]), np.array([0.0, 0.0, -10.0])
POST = (0.1, 0.6)  # width and height (m) of the post 3 m from the camera


def post(path: str, x: float, z: float, scale: float = 1.0) -> str:
    w, h = POST[0] * scale, POST[1] * scale
    points, counts, indices = box_mesh((x - w / 2, 0.0, z - w / 2), (x + w / 2, h, z + w / 2))
    return mesh(path, points, counts, indices)


def cam(eye=EYE, target=TARGET, frames: dict | None = None) -> str:
    transform = {t: look_at(e, target) for t, e in frames.items()} if frames else look_at(eye, target)
    return prim("Camera", "/Cam", xform(transform), attr("float", "focalLength", 20.0),
                attr("float", "horizontalAperture", 20.0), attr("float", "verticalAperture", 20.0),
                attr("float2", "clippingRange", (0.01, 1000.0)))


def stage(folder: Path, *prims: str, cascades: int = 0, camera: str | None = None, **kw) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return write_stage(folder, ground(size=100.0), *prims, material(), camera or cam(),
                       sun(TO_SUN, attr("int", "luces:shadow:cascades", cascades)), **kw)


def shadow(scene, ctx, frames=(1.0,)) -> tuple[Renderer, dict[float, np.ndarray]]:
    renderer = Renderer(scene, RenderSettings(width=SIZE, height=SIZE, aovs=("shadow",)), ctx=ctx,
                        frames=list(frames))
    return renderer, {t: aov(renderer, renderer.frame(t), "/Sun") for t in frames}


def edge_positions(vis: np.ndarray, truth: np.ndarray, pad: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, ours, exact): the left and right shadow edge (columns, sub-pixel) of each row inside
    each shadow of ``truth`` (0 shadowed, 1 lit, NaN off the ground), rows next to a shadow's tip
    or base left out (their edge runs along the row)."""
    shaded = np.isfinite(truth) & (truth < 0.5)
    rows, ours, exact = [], [], []
    for r in range(1, truth.shape[0] - 1):
        runs = np.split(np.nonzero(shaded[r])[0], np.nonzero(np.diff(np.nonzero(shaded[r])[0]) > 1)[0] + 1)
        for cols in runs:
            if len(cols) < 3:
                continue
            a, b, mid = cols[0] - pad, cols[-1] + pad + 1, (cols[0] + cols[-1] + 1) // 2
            if a < 0 or b > truth.shape[1] or not all(np.all(np.isfinite(truth[k, a:b])) and shaded[k, mid]
                                                      for k in (r - 1, r, r + 1)):
                continue

            def left_right(v: np.ndarray) -> tuple[float, float]:
                s = 1.0 - np.clip(v[r], 0.0, 1.0)
                return mid - float(s[a:mid].sum()), mid + float(s[mid:b].sum())

            rows.append(r)
            ours.append(left_right(vis))
            exact.append(left_right(truth))
    return np.array(rows), np.array(ours).reshape(-1, 2), np.array(exact).reshape(-1, 2)


def edge_error(vis: np.ndarray, scene, t: float = 1.0) -> np.ndarray:
    """Per shadow row, the larger of its two edges' distance (pixels) from the exact ones."""
    ref = reference(scene, t, SIZE, SIZE)
    truth = np.where(floor_hits(ref), ref.visibility["/Sun"], np.nan)
    rows, ours, exact = edge_positions(vis, truth)
    assert len(rows) > 20
    return np.abs(ours - exact).max(axis=1)


def test_a_posts_shadow_edge_is_within_a_pixel_with_cascades_and_not_without(tmp_path, gl_ctx):
    """Three cascades of 1024 texels put the post's shadow edges within a pixel of the reference,
    and so does the plan's choice (the default, cascades 0: the fewest cascades, then the smallest
    size up to 4x, whose texels are no larger than the pixels; here one map grown to 4096); one
    1024 map over the ground is off by more than 1.5 px on most rows."""
    errors, layouts = {}, {}
    for cascades in (3, 0, 1):
        scene = load_usd(stage(tmp_path / str(cascades), post("/Post", 0.3, -3.0), cascades=cascades))
        renderer, vis = shadow(scene, gl_ctx)
        errors[cascades] = edge_error(vis[1.0], scene)
        sun = renderer.plan.shadowed[0]
        layouts[cascades] = (sun.cascades, sun.resolution)
        assert renderer.counters.shadow_passes == sun.cascades  # one depth pass per cascade tile
    assert layouts == {3: (3, 1024), 0: (1, 4096), 1: (1, 1024)}
    for cascades in (3, 0):
        assert errors[cascades].max() <= 1.0, f"{layouts[cascades]}: edge {errors[cascades].max():.2f} px off"
    assert np.median(errors[1]) > 1.5, f"one map: median edge error only {np.median(errors[1]):.2f} px"


def test_no_seam_at_the_cascade_splits(tmp_path, gl_ctx):
    """Posts as large on screen at every depth, seen from 8 m up: a shadow that straddles a split
    has edges within a pixel of the reference and on average no farther from it than the worst
    shadow in the middle of a cascade (+0.05 px)."""
    high = cam(eye=HIGH, target=HIGH_TARGET)  # above the tallest post
    bare = load_usd(stage(tmp_path / "bare", cascades=4, camera=high))
    plan = make_plan(bare, [1.0], PlanSettings(width=SIZE, height=SIZE), bare.cameras[0])
    views = plan.frames[0].views[plan.shadowed[0].index]
    splits = [v.split for v in views[:-1]]
    assert len(splits) == 3
    length = POST[1] * np.tan(np.radians(55.0))  # the shadow's length per unit of post scale
    forward = (HIGH_TARGET - HIGH) / np.linalg.norm(HIGH_TARGET - HIGH)
    ahead = forward[[0, 2]] / np.linalg.norm(forward[[0, 2]])
    posts, centres = [], {}
    for k, split in enumerate(splits):
        mid_next = np.sqrt(split * splits[k + 1]) if k + 1 < len(splits) else 1.25 * split
        for lane, (name, depth) in enumerate((("split", split), ("mid", mid_next)), start=2 * k):
            scale = depth / 3.0
            along = (depth + HIGH[1] * forward[1]) / float(forward[[0, 2]] @ ahead)  # on the ground at that depth
            side = (lane % 3 - 1) * 0.2 * depth  # three lanes: no shadow runs into a nearer post
            middle = np.array([ahead[0], ahead[1]]) * along + np.array([ahead[1], -ahead[0]]) * side
            base = middle - 0.5 * length * scale * np.array([-TO_SUN[0], -TO_SUN[2]]) / np.linalg.norm(TO_SUN[[0, 2]])
            posts.append(post(f"/Post{k}{name}", float(base[0]), float(base[1]), scale))
            centres[(k, name)] = middle
    scene = load_usd(stage(tmp_path / "posts", *posts, cascades=4, camera=high))
    renderer, vis = shadow(scene, gl_ctx)
    assert [v.split for v in renderer.plan.frames[0].views[renderer.plan.shadowed[0].index][:-1]] == splits
    ref = reference(scene, 1.0, SIZE, SIZE)
    truth = np.where(floor_hits(ref), ref.visibility["/Sun"], np.nan)
    rows, ours, exact = edge_positions(vis[1.0], truth)
    err = np.abs(ours - exact).max(axis=1)
    position = np.full((SIZE * SIZE, 3), np.nan)
    position[ref.hits.pixels] = ref.hits.position
    ground_xz = position.reshape(SIZE, SIZE, 3)[rows, exact.mean(axis=1).astype(int)][:, [0, 2]]
    keys = list(centres)
    owner = np.argmin([np.linalg.norm(ground_xz - centres[key], axis=1) for key in keys], axis=0)
    by = {key: err[owner == i] for i, key in enumerate(keys)}
    worst_mid = max(by[(k, "mid")].mean() for k in range(len(splits)))
    for k in range(len(splits)):
        at_split, mid = by[(k, "split")], by[(k, "mid")]
        assert len(at_split) > 10 and len(mid) > 4, (k, len(at_split), len(mid))
        assert at_split.mean() <= worst_mid + 0.05, f"split {k}: {at_split.mean():.2f} px, mid-cascade {worst_mid:.2f}"
        assert at_split.max() <= 1.0, f"split {k}: an edge {at_split.max():.2f} px off"


@pytest.mark.parametrize("cascades", [3, 0])
def test_sub_texel_camera_steps_do_not_make_shadows_shimmer(tmp_path, gl_ctx, cascades):
    """The camera moves a quarter of the first tile's texel per frame: each frame's cascades (or
    the plan's map fitted to the view) are fitted anew, and the post's shadow edges move less than
    half a pixel between frames."""
    first = load_usd(stage(tmp_path / "still", post("/Post", 0.3, -3.0), cascades=cascades))
    plan = make_plan(first, [1.0], PlanSettings(width=SIZE, height=SIZE), first.cameras[0])
    texel = plan.frames[0].views[plan.shadowed[0].index][0].texel_world
    frames = {float(t): EYE + np.array([0.25, 0.0, 0.1]) * texel * (t - 1) for t in range(1, 6)}
    scene = load_usd(stage(tmp_path / "moving", post("/Post", 0.3, -3.0), camera=cam(frames=frames),
                           cascades=cascades, start=1.0, end=5.0))
    renderer, vis = shadow(scene, gl_ctx, tuple(frames))
    sun = renderer.plan.shadowed[0]
    assert renderer.counters.shadow_passes == sun.cascades * len(frames)  # refitted on each frame
    ref = reference(scene, 1.0, SIZE, SIZE)
    truth = np.where(floor_hits(ref), ref.visibility["/Sun"], np.nan)
    edges = [edge_positions(vis[t], truth)[1] for t in frames]
    steps = np.abs(np.diff(np.stack(edges), axis=0))
    assert steps.max() < 0.5, f"an edge moved {steps.max():.2f} px between frames"


def test_a_sun_over_a_small_area_keeps_one_map(tmp_path):
    """A 4 m ground seen whole from 5 m: one 1024 map's texels are smaller than the pixels."""
    path = write_stage(tmp_path, ground(size=4.0), post("/Post", 0.3, -0.5), material(),
                       cam(eye=(0.0, 3.0, 4.0), target=(0.0, 0.0, 0.0)), sun(TO_SUN))
    scene = load_usd(path)
    plan = make_plan(scene, [1.0], PlanSettings(width=SIZE, height=SIZE), scene.cameras[0])
    assert [s.cascades for s in plan.shadowed] == [1]
    assert "SHADOW_CASCADES" not in plan.defines


@pytest.mark.parametrize("authored", [2, 3])
def test_inspect_shows_the_cascades(tmp_path, authored):
    scene = load_usd(stage(tmp_path, post("/Post", 0.3, -3.0), cascades=authored))
    plan = make_plan(scene, [1.0], PlanSettings(width=SIZE, height=SIZE), scene.cameras[0])
    report = plan_report(plan, scene)
    entry = next(light for light in report["lights"] if light["path"] == "/Sun")["shadow"]
    assert entry["cascades"] == authored and entry["tiles"] == authored
    splits = report["frames"][0]["cascade_splits"]["/Sun"]
    assert len(splits) == authored - 1 and splits == sorted(splits) and splits[0] > 0.5
    assert report["totals"]["shadow_tiles_drawn"] == authored
    assert "SHADOW_CASCADES" in report["variant"]


def test_over_budget_the_maps_that_see_nothing_on_screen_are_halved_first(tmp_path):
    """A sun in two cascades, a spot on the post and two spots aimed away from the view: five 1024
    tiles, a 4096x2048 atlas; in 16 MiB (2048^2) the two spots that light nothing the camera sees give
    way and the others keep their 1024 texels."""
    def spot(path: str, eye, target) -> str:
        return light("SphereLight", path, look_at(eye, target), attr("float", "inputs:shaping:cone:angle", 30.0),
                     intensity=5.0)
    path = write_stage(tmp_path, ground(size=100.0), post("/Post", 0.3, -3.0), material(), cam(),
                       sun(TO_SUN, attr("int", "luces:shadow:cascades", 2)),
                       spot("/Seen", (0.3, 3.0, -2.0), (0.3, 0.0, -3.0)),
                       spot("/AwayA", (0.0, 2.0, 5.0), (0.0, 0.0, 12.0)),
                       spot("/AwayB", (3.0, 2.0, 5.0), (3.0, 0.0, 12.0)))
    scene = load_usd(path)
    plan = make_plan(scene, [1.0], PlanSettings(width=SIZE, height=SIZE, shadow_budget_bytes=16 << 20),
                     scene.cameras[0])
    assert {s.path: s.resolution for s in plan.shadowed} == {"/Sun": 1024, "/Seen": 1024, "/AwayA": 512,
                                                             "/AwayB": 512}
    assert plan.atlas_size == (2048, 2048)
    assert plan.warnings == [f"/Away{k}: shadow map lowered from 1024 to 512 to fit the 16 MiB shadow budget "
                             "(its tiles see nothing the camera sees)" for k in "AB"]
