"""Shadow maps against the exact reference (Embree shadow rays) and against closed forms.

The rasterizer's shadow AOV (one visibility channel per shadowed light, in ``plan.shadowed``
order) is compared with ``renderer.reference.render``'s per-light visibility: a pixel disagrees
when the two lie on different sides of 0.5; pixels where the reference is NaN (no hit, N.L <= 0,
outside a cone) and a band around the reference's true shadow edges (its edge mask dilated by one
pixel) are left out, because there a shadow map's texel grid legitimately moves the edge by up
to a texel. The metric is benchmarks/shadow_quality.py's, the one docs/ACCURACY.md reports.
"""
from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import attr, box_mesh, camera, ground, light, material, mesh, prim, translate, write_stage, xform
from renderer.cli import main
from renderer.errors import RenderError, SceneError
from renderer.limits import MAX_SHADOW_RESOLUTION, MAX_SHADOW_TILES
from renderer.io.usd import load_usd
from renderer.plan import PlanSettings, make_plan
from renderer.reference import render as reference
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene import SPHERE, Light, Track
from renderer.scene.frame import scene_light
from renderer.scene.camera import look_at
from renderer.shadows.frusta import CUBE_MARGIN_TEXELS, box_corners, cube_margin, cube_views, spot_view
from renderer.shadows.settings import MAX_SOFT_TEXELS

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the metric lives with the benchmark that reports it, benchmarks/shadow_quality.py
from benchmarks.shadow_quality import edge_band, relative_rmse, visibility_mismatch  # noqa: E402

SCENES = ROOT / "scenes"
MISMATCH_LIMIT = 0.005  # the 0.5 % of compared pixels


def shadowed_render(scene, ctx, size: tuple[int, int], frames=(1.0,), **settings) -> tuple[Renderer, dict]:
    """Render ``frames`` with the shadow AOV: (renderer, {t: (H, W, 4 + lights) pixels})."""
    w, h = size
    renderer = Renderer(scene, RenderSettings(width=w, height=h, aovs=("shadow",), **settings), ctx=ctx,
                        frames=list(frames))
    return renderer, {t: renderer.frame(t) for t in frames}


def aov(renderer: Renderer, pixels: np.ndarray, path: str) -> np.ndarray:
    """The visibility channel of the light at ``path``."""
    index = [s.path for s in renderer.plan.shadowed].index(path)
    return pixels[..., 4 + index]


def sun(towards, *lines: str, path: str = "/Sun", **inputs) -> str:
    """A distant light whose +Z (the direction towards it) is ``towards``; normalized, so its
    intensity is the irradiance E at normal incidence."""
    d = np.asarray(towards, dtype=np.float64)
    return light("DistantLight", path, look_at(d / np.linalg.norm(d), (0.0, 0.0, 0.0)), *lines,
                 intensity=inputs.pop("intensity", 3.0), normalize=True, **inputs)


def grazing(zenith_degrees: float, azimuth_degrees: float = 0.0) -> np.ndarray:
    """Unit direction ``zenith_degrees`` from +Y, turned ``azimuth_degrees`` about +Y from +X."""
    z, a = math.radians(zenith_degrees), math.radians(azimuth_degrees)
    return np.array([math.sin(z) * math.cos(a), math.cos(z), -math.sin(z) * math.sin(a)])


def floor_hits(ref) -> np.ndarray:
    """(H, W) mask of pixels whose camera ray hits instance 0 (the ground in these stages)."""
    mask = np.zeros(ref.hits.width * ref.hits.height, dtype=bool)
    mask[ref.hits.pixels[ref.hits.instance == 0]] = True
    return mask.reshape(ref.hits.height, ref.hits.width)


def cube(path: str, centre, size: float, *lines: str) -> str:
    """A UsdGeom.Cube (flat faces) of edge ``size`` centred at ``centre``."""
    return prim("Cube", path, attr("double", "size", size), xform(translate(centre)), *lines,
                "rel material:binding = </Mat>", meta='    prepend apiSchemas = ["MaterialBindingAPI"]')


# -- the reference scenes --------------------------------------------------------------------

REFERENCE_SCENES = {"courtyard.usda": (256, 144), "shadow_box.usda": (256, 144),
                    "pillar_ring.usda": (192, 192), "spot_table.usda": (192, 192)}


@pytest.mark.parametrize("name", list(REFERENCE_SCENES))
def test_visibility_matches_the_reference_at_default_settings(name, gl_ctx):
    scene = load_usd(SCENES / name)
    size = REFERENCE_SCENES[name]
    renderer, frames = shadowed_render(scene, gl_ctx, size)
    ref = reference(scene, 1.0, *size)
    delta = [light.path for light in scene.lights if light.kind != "dome"]
    assert [s.path for s in renderer.plan.shadowed] == delta  # every delta light casts shadows
    for path in delta:
        m = visibility_mismatch(aov(renderer, frames[1.0], path), ref.visibility[path])
        assert m.compared > 0.2 * size[0] * size[1] / len(delta) ** 2 and m.shadowed > 20, (path, m)
        assert m.fraction < MISMATCH_LIMIT, f"{name} {path}: {m.bad} of {m.compared} pixels disagree"


def test_animated_shadows_follow_the_lights_frame_by_frame(gl_ctx):
    """Three frames of the demo: the sun turns, the orbiting lamp moves, the spots stay (their maps
    are reused from frame to frame and must still be right)."""
    scene = load_usd(SCENES / "courtyard.usda")
    times = (1.0, 17.0, 33.0)
    renderer, frames = shadowed_render(scene, gl_ctx, (256, 144), times)
    moved = set()
    previous = None
    for t in times:
        ref = reference(scene, t, 256, 144)
        for s in renderer.plan.shadowed:
            m = visibility_mismatch(aov(renderer, frames[t], s.path), ref.visibility[s.path])
            assert m.fraction < MISMATCH_LIMIT and m.shadowed > 20, (t, s.path, m)
        if previous is not None:
            moved |= {p for p, v in ref.visibility.items() if not np.array_equal(v, previous[p], equal_nan=True)}
        previous = ref.visibility
    assert moved == {"/World/Lights/Sun", "/World/Lights/Orbit/Lamp"}
    assert renderer.counters.shadow_reuses == 4  # two spots on frames 17 and 33
    assert renderer.counters.shadow_passes == 3 * (1 + 6) + 2  # sun + lamp cube each frame, spots once


def box_stage(folder: Path, *lines: str, zenith: float = 45.0, start: float | None = None,
              end: float | None = None, eye=(2.5, 3.0, 3.5), target=(0.8, 0.2, 0.0)) -> Path:
    """A 1 m cube resting on a 12 m ground, lit from -X by a distant light ``zenith`` degrees
    from the ground's normal, with ``lines`` on the light."""
    return write_stage(folder, ground(size=12.0), cube("/Box", (0.0, 0.5, 0.0), 1.0), material(),
                       camera(eye=eye, target=target), sun(grazing(zenith, 180.0), *lines), start=start, end=end)


def test_shadow_enable_time_samples_switch_the_shadow_at_the_right_frames(tmp_path, gl_ctx):
    """shadow:enable held at true from 1, false from 3, true again from 5 (USD holds bool samples)."""
    stage = box_stage(tmp_path, attr("bool", "inputs:shadow:enable", {1.0: True, 3.0: False, 5.0: True}),
                      start=1.0, end=5.0)
    scene = load_usd(stage)
    times = (1.0, 2.0, 3.0, 4.0, 5.0)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96), times)
    for t in times:
        on = t not in (3.0, 4.0)
        ref = reference(scene, t, 96, 96).visibility["/Sun"]
        vis = aov(renderer, frames[t], "/Sun")
        m = visibility_mismatch(vis, ref)
        assert m.fraction < MISMATCH_LIMIT and (m.shadowed > 80 if on else m.shadowed == 0), (t, m)
        if not on:
            assert np.all(vis[~np.isnan(ref)] == 1.0)
    # drawn on 1; reused on 2 and on 5: nothing moved, so frame 5's content key is frame 1's and its
    # tile was left alone while the shadow was off (frame 5's visibility is checked above)
    assert renderer.counters.shadow_passes == 1 and renderer.counters.shadow_reuses == 2
    # While off, the light's shadowed slot holds an inert record and the light is shaded with the
    # unshadowed ones: the frame is the render of the same stage with shadows off.
    (tmp_path / "off").mkdir()
    unshadowed = load_usd(box_stage(tmp_path / "off", attr("bool", "inputs:shadow:enable", False)))
    plain = Renderer(unshadowed, RenderSettings(width=96, height=96), ctx=gl_ctx, frames=[3.0]).frame(3.0)
    np.testing.assert_allclose(frames[3.0][..., :4], plain, rtol=1e-5, atol=1e-7)


# -- bias: acne, peter-panning, seams --------------------------------------------------------

def rotation(axis, degrees: float) -> np.ndarray:
    """4x4 rotation about a unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    a = math.radians(degrees)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + math.sin(a) * cross + (1 - math.cos(a)) * cross @ cross
    return m


TILT = rotation((1.0, 0.0, 0.4), 35.0)
GRAZING = 85.0  # degrees between the plane's normal and the light


ACNE_CASES = [pytest.param(case, filt, id=f"{filt or 'default'}-{case}")
              for filt in (None, "hard", "pcf-kernel-4", "pcss")
              for case in ("distant", "distant-diagonal", "distant-tilted-plane", "spot", "point")]


@pytest.mark.parametrize("case, filt", ACNE_CASES)
def test_no_acne_on_an_unoccluded_plane_lit_at_85_degrees(tmp_path, gl_ctx, case, filt):
    """A lone plane, its own only caster: every pixel the light reaches is fully lit. Distant
    lights at exactly 85 degrees; the spot and point light 0.2 m above the plane light the visible
    part (1.5 .. 4 m away) at 82 .. 87 degrees."""
    frame = TILT if case == "distant-tilted-plane" else np.eye(4)
    up = frame[:3, :3]
    lines = ['int luces:shadow:kernel = 4'] if filt == "pcf-kernel-4" else []
    if case.startswith("distant"):
        towards = up @ grazing(GRAZING, 37.0 if case == "distant-diagonal" else 0.0)
        lamp = sun(towards, *lines)
        eye, target = up @ np.array([0.0, 4.0, 5.0]), np.zeros(3)
    else:
        position = look_at((0.0, 0.2, 0.0), (0.0, 0.0, 2.7))  # the spot's -Z (its axis) at the view
        cone = {"shaping_cone_angle": 60.0} if case == "spot" else {}
        lamp = light("SphereLight", "/Lamp", position, *lines, intensity=50.0, radius=0.05, treatAsPoint=True, **cone)
        eye, target = np.array([2.0, 2.0, -1.0]), np.array([0.0, 0.0, 2.7])
    stage = write_stage(tmp_path, ground("/Ground", 40.0, 0.0, "/Mat", xform(frame)), material(),
                        camera(eye=tuple(eye), target=tuple(target)), lamp)
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96), shadow_filter=filt if filt in ("hard", "pcss") else None)
    ref = reference(scene, 1.0, 96, 96).visibility[renderer.plan.shadowed[0].path]
    reached = ~np.isnan(ref)
    assert reached.sum() > 2000 and np.all(ref[reached] == 1.0)
    vis = aov(renderer, frames[1.0], renderer.plan.shadowed[0].path)
    assert vis[reached].min() == 1.0, f"{int((vis[reached] < 1).sum())} pixels shadowed, min {vis[reached].min()}"


def contact_gap(folder: Path, gl_ctx, zenith: float, resolution: int | None) -> tuple[float, float, float]:
    """A 1 m cube on the ground, lit from -X: its shadow starts at the face x = 0.5. Returns (gap,
    texel, finest): the farthest ground point beyond that face, within 8 texels of it and away from
    the shadow's sides, that the shadow map leaves lit although the reference has it in shadow
    (0 when none); the shadow texel's world size; the nearest compared point to the face."""
    # one map (no cascades): the texel the strip is measured in is the map's
    stage = box_stage(folder, attr("int", "luces:shadow:cascades", 1),
                      *([attr("int", "luces:shadow:resolution", resolution)] if resolution else []),
                      zenith=zenith, eye=(1.6, 1.0, 1.3), target=(0.6, 0.0, 0.0))
    scene = load_usd(stage)
    size = 128
    renderer, frames = shadowed_render(scene, gl_ctx, (size, size))
    texel = renderer.plan.frames[0].views[renderer.plan.shadowed[0].index][0].texel_world
    ref = reference(scene, 1.0, size, size)
    hits = ref.hits
    vis = aov(renderer, frames[1.0], "/Sun").reshape(-1)[hits.pixels]
    truth = ref.visibility["/Sun"].reshape(-1)[hits.pixels]
    x, z = hits.position[:, 0] - 0.5, hits.position[:, 2]
    strip = (hits.instance == 0) & (x > 0.0) & (x < 8 * texel) & (np.abs(z) < 0.5 - 2 * texel)
    assert np.all(truth[strip] == 0.0) and strip.sum() > 100
    leaks = strip & (vis > 0.5)
    return float(x[leaks].max(initial=0.0)), texel, float(x[strip].min())


@pytest.mark.parametrize("zenith", [45.0, 80.0])
@pytest.mark.parametrize("resolution", [None, 256], ids=["default", "256"])
def test_shadow_reaches_the_contact_point_of_a_cube_on_the_ground(tmp_path, gl_ctx, zenith, resolution):
    """Peter-panning: the lit gap between the cube's base and its shadow is under one shadow texel."""
    gap, texel, finest = contact_gap(tmp_path, gl_ctx, zenith, resolution)
    assert finest < 0.25 * texel  # the image resolves a quarter texel next to the face
    assert gap < texel, f"lit gap {gap * 1000:.1f} mm at the contact, one texel is {texel * 1000:.1f} mm"


ROOM_LAMP = (0.4, 1.9, -0.3)


def room_stage(folder: Path) -> Path:
    """A closed 6 x 3 x 6 m room (faces inward), a pillar and a crate, a point light inside."""
    points, counts, indices = box_mesh((-3.0, 0.0, -3.0), (3.0, 3.0, 3.0))
    inward = [i for q in range(6) for i in indices[4 * q:4 * q + 4][::-1]]
    pillar = prim("Cylinder", "/Pillar", attr("double", "radius", 0.15), attr("double", "height", 2.6),
                  'uniform token axis = "Y"', xform(translate((1.3, 1.3, 0.6))), "rel material:binding = </Mat>",
                  meta='    prepend apiSchemas = ["MaterialBindingAPI"]')
    return write_stage(folder, mesh("/Room", points, counts, inward), pillar,  # on the +X/+Z seam
                       cube("/Crate", (-1.4, 0.3, 0.3), 0.6), material(),  # across the -Y/-X seam
                       camera(eye=(-2.6, 2.6, 2.6), target=(1.0, 0.6, -1.2), focal=10.0),
                       light("SphereLight", "/Lamp", translate(ROOM_LAMP), intensity=2000.0, radius=0.05))


@pytest.mark.parametrize("resolution, filt, exact", [(None, None, True), (256, None, True), (256, "hard", True),
                                                     (256, "pcss", False), (64, None, False)],
                         ids=["default", "256-pcf", "256-hard", "256-pcss", "64-pcf"])
def test_no_seams_between_a_point_lights_cube_faces(tmp_path, gl_ctx, resolution, filt, exact):
    """Pixels within 8 texels of an edge between two cube faces (the two largest |components| of
    the direction from the light nearly equal) have the reference's visibility: on the same side of
    0.5 and, where texels are small against pixels (>= 256) and the filter is PCF or hard, exactly
    0 or 1 like the reference (a seam would show as a partly shadowed line)."""
    scene = load_usd(room_stage(tmp_path))
    size = 128
    renderer, frames = shadowed_render(scene, gl_ctx, (size, size), shadow_resolution=resolution,
                                       shadow_filter=filt)
    res = renderer.plan.shadowed[0].resolution
    ref = reference(scene, 1.0, size, size)
    hits = ref.hits
    d = np.sort(np.abs(hits.position - np.array(ROOM_LAMP)), axis=1)
    seam = np.zeros(size * size, dtype=bool)
    seam[hits.pixels] = 1.0 - d[:, 1] / d[:, 2] < 16.0 / res
    seam = seam.reshape(size, size)
    truth = ref.visibility["/Lamp"]
    compared = seam & ~np.isnan(truth) & ~edge_band(truth)
    vis = aov(renderer, frames[1.0], "/Lamp")
    wrong = compared & ((vis > 0.5) != (truth > 0.5))
    assert compared.sum() > 150 and (compared & (truth == 0.0)).sum() > 20
    assert wrong.sum() == 0, f"{int(wrong.sum())} of {int(compared.sum())} seam pixels disagree"
    if exact:
        assert np.array_equal(vis[compared], truth[compared])


# -- ShadowAPI, linking, opting out of casting ------------------------------------------------

DIAGONAL = (1.0, 1.0, 0.0)  # towards the light: a plate at height 1 shadows the floor 1 m towards -X
PLATES = {"/PlateA": -0.8, "/PlateB": 0.8}  # z of two 1 m plates at height 1 (the occluder is sqrt 2 away)
E_SUN = 3.0
LAMBERT = 0.5 / math.pi  # conftest's material: Lambertian, albedo 0.5


def plates_stage(folder: Path, *light_lines: str, plate_lines: dict[str, tuple[str, ...]] | None = None,
                 **light_inputs) -> Path:
    plates = [ground(path, 1.0, 1.0, "/Mat", xform(translate((0.0, 0.0, z))), *(plate_lines or {}).get(path, ()))
              for path, z in PLATES.items()]
    return write_stage(folder, ground(size=8.0), *plates, material(), camera(eye=(-0.5, 5.0, 0.01), target=(-0.5, 0.0, 0.0)),
                       sun(DIAGONAL, *light_lines, intensity=E_SUN, **light_inputs))


def footprints(ref, margin: float = 0.1) -> dict[str, np.ndarray]:
    """Per plate, the floor pixels at least ``margin`` inside its shadow's square (x in -1.5..-0.5)."""
    hits = ref.hits
    x, z = hits.position[:, 0], hits.position[:, 2]
    out = {}
    for path, zc in PLATES.items():
        inside = (hits.instance == 0) & (np.abs(x + 1.0) < 0.5 - margin) & (np.abs(z - zc) < 0.5 - margin)
        mask = np.zeros(hits.width * hits.height, dtype=bool)
        mask[hits.pixels[inside]] = True
        out[path] = mask.reshape(hits.height, hits.width)
    return out


def plates_render(stage: Path, gl_ctx, size: int = 96):
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (size, size))
    ref = reference(scene, 1.0, size, size)
    return frames[1.0], aov(renderer, frames[1.0], "/Sun"), ref, footprints(ref)


def test_shadow_color_tints_the_shadow(tmp_path, gl_ctx):
    """Lit floor: rho/pi * E * cos 45; in shadow the light's contribution times shadow:color."""
    tint = (0.25, 0.5, 1.0)
    pixels, vis, ref, feet = plates_render(plates_stage(tmp_path, attr("color3f", "inputs:shadow:color", tint)), gl_ctx)
    lit = LAMBERT * E_SUN * math.cos(math.pi / 4)
    shade = feet["/PlateA"] | feet["/PlateB"]
    assert shade.sum() > 300 and np.all(vis[shade] == 0.0)
    np.testing.assert_allclose(pixels[shade][:, :3], np.tile(np.multiply(lit, tint), (shade.sum(), 1)), rtol=1e-5)
    np.testing.assert_allclose(ref.beauty[shade][:, :3], pixels[shade][:, :3], rtol=1e-5)
    open_floor = floor_hits(ref) & (ref.visibility["/Sun"] == 1.0) & ~edge_band(ref.visibility["/Sun"])
    np.testing.assert_allclose(pixels[open_floor][:, :3], lit, rtol=1e-5)


FALLOFF_CASES = {  # (distance, falloff, gamma) -> visibility under a plate sqrt(2) away (UsdLux ShadowAPI)
    "beyond-distance": ((1.2, -1.0, 1.0), 1.0),
    "within-distance": ((1.6, -1.0, 1.0), 0.0),
    "before-the-zone": ((2.0, 0.5, 1.0), 0.0),  # zone 1.5 .. 2
    "in-the-zone": ((1.6, 0.4, 1.0), 1.0 - (1.6 - math.sqrt(2.0)) / 0.4),
    "in-the-zone-gamma-2": ((2.0, 1.0, 2.0), 1.0 - (2.0 - math.sqrt(2.0)) ** 2),
    "zone-wider-than-distance": ((2.0, 5.0, 1.0), 1.0 - (2.0 - math.sqrt(2.0)) / 2.0),  # clamped to 2
}


@pytest.mark.parametrize("case", list(FALLOFF_CASES))
def test_shadow_distance_and_falloff(tmp_path, gl_ctx, case):
    """Full shadow up to distance - falloff, strength ((distance - x) / falloff)^gamma in the zone,
    none beyond distance. The shadow map measures x as the depth gap along the light (exact for a
    distant light) between biased depths: the plate's depth carries the slope-scaled polygon offset
    (1.5 x bias x its 45-degree slope = 1.5 texels, more where GL sums both slopes) and the floor
    point moves by the normal offset (1 texel along the normal = 0.7 texel along the light), so x
    reads short by 2.2 .. 3 texels (2.9 measured at 1024 and 4096). The tolerance is 3.5 texels
    times the steepest slope of the strength, gamma / falloff, plus 1e-3."""
    (distance, falloff, gamma), expected = FALLOFF_CASES[case]
    inputs = {"shadow_distance": distance, "shadow_falloff": falloff, "shadow_falloffGamma": gamma}
    stage = plates_stage(tmp_path, **inputs)
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96))
    vis = aov(renderer, frames[1.0], "/Sun")
    ref = reference(scene, 1.0, 96, 96)
    shade = footprints(ref)["/PlateA"]
    assert shade.sum() > 150
    np.testing.assert_allclose(ref.visibility["/Sun"][shade], expected, atol=1e-6)
    texel = renderer.plan.frames[0].views[0][0].texel_world
    slope = gamma / min(falloff, distance) if falloff > 0 else 0.0  # the zone is clamped to the distance
    np.testing.assert_allclose(vis[shade], expected, atol=3.5 * slope * texel + 1e-3)


@pytest.mark.parametrize("lines, casting", [
    (['rel collection:shadowLink:excludes = </PlateA>'], {"/PlateA": False, "/PlateB": True}),
    (['uniform bool collection:shadowLink:includeRoot = 0', 'rel collection:shadowLink:includes = </PlateA>'],
     {"/PlateA": True, "/PlateB": False}),
], ids=["excludes", "includes-without-root"])
def test_shadow_linking(tmp_path, gl_ctx, lines, casting):
    """collection:shadowLink picks which prims shadow this light: the plates' analytic shadow
    squares, and the reference, which links the same way."""
    _, vis, ref, feet = plates_render(plates_stage(tmp_path, *lines), gl_ctx)
    for path, casts in casting.items():
        assert feet[path].sum() > 150
        assert np.all(vis[feet[path]] == (0.0 if casts else 1.0)), path
        assert np.all(ref.visibility["/Sun"][feet[path]] == (0.0 if casts else 1.0)), path
    assert visibility_mismatch(vis, ref.visibility["/Sun"]).fraction < MISMATCH_LIMIT


@pytest.mark.parametrize("opt_out", ["bool primvars:luces:castShadows = 0",
                                     "int primvars:ri:attributes:visibility:transmission = 0"],
                         ids=["luces-castShadows", "renderman-transmission"])
def test_prims_that_opt_out_of_casting(tmp_path, gl_ctx, opt_out):
    _, vis, ref, feet = plates_render(plates_stage(tmp_path, plate_lines={"/PlateA": (opt_out,)}), gl_ctx)
    assert np.all(vis[feet["/PlateA"]] == 1.0) and np.all(vis[feet["/PlateB"]] == 0.0)
    assert np.all(ref.visibility["/Sun"][feet["/PlateA"]] == 1.0)
    assert visibility_mismatch(vis, ref.visibility["/Sun"]).fraction < MISMATCH_LIMIT


# -- bad input ---------------------------------------------------------------------------------

def luces(capsys, *argv) -> tuple[int, str]:
    """``luces`` in-process: (exit code, its one error line); argparse's own errors exit too."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if "error" in line]
    assert len(lines) == 1, err
    return code, lines[0]


BAD_RESOLUTIONS = [pytest.param("int", 0, id="zero"), pytest.param("int", -512, id="negative"),
                   pytest.param("int", MAX_SHADOW_RESOLUTION + 1, id="over-the-limit"),
                   pytest.param("float", 512.5, id="non-integer"),
                   pytest.param("string", '"big"', id="string")]


@pytest.mark.parametrize("type_name, value", BAD_RESOLUTIONS)
def test_bad_shadow_resolution_attribute_names_the_light(tmp_path, type_name, value):
    stage = box_stage(tmp_path, f"{type_name} luces:shadow:resolution = {value}")
    with pytest.raises(SceneError) as err:
        scene = load_usd(stage)
        make_plan(scene, [1.0], PlanSettings(width=64, height=64), scene.camera())
    assert err.value.where == "/Sun" and "luces:shadow:resolution" in str(err.value)


@pytest.mark.parametrize("type_name, value", BAD_RESOLUTIONS[:3])
def test_bad_shadow_resolution_attribute_through_the_cli(tmp_path, capsys, type_name, value):
    stage = box_stage(tmp_path, f"{type_name} luces:shadow:resolution = {value}")
    code, line = luces(capsys, "render", stage, "-o", tmp_path / "f.####.exr", "--width", "32", "--height", "32",
                       "--quiet")
    assert code == 1 and "/Sun" in line and "luces:shadow:resolution" in line and str(value) in line
    assert not list(tmp_path.glob("f.*.exr"))


@pytest.mark.parametrize("value", ["0", "-64", "512.5", str(MAX_SHADOW_RESOLUTION + 1), "lots"])
def test_bad_shadow_resolution_on_the_command_line(tmp_path, capsys, value):
    code, line = luces(capsys, "render", box_stage(tmp_path), "-o", tmp_path / "f.####.exr", "--quiet",
                       "--width", "32", "--height", "32", f"--shadow-resolution={value}")
    assert code == 2 and "shadow" in line and "resolution" in line and value in line
    assert not list(tmp_path.glob("f.*.exr"))


def point_lights(folder: Path, count: int) -> Path:
    """``count`` point lights (six cube tiles each) over a ground with a cube."""
    lamps = [light("SphereLight", f"/Lamp{i}", translate((math.cos(i), 2.0, math.sin(i))), intensity=5.0)
             for i in range(count)]
    return write_stage(folder, ground(size=12.0), cube("/Box", (0.0, 0.5, 0.0), 1.0), material(), camera(), *lamps)


def test_a_shadow_budget_that_cannot_fit_lowers_the_largest_maps_with_a_warning(tmp_path, gl_ctx, capsys):
    """The demo's nine 1024 tiles (a 4096^2 atlas, 64 MiB) in 1 MiB: maps are halved, the one whose
    texels are smallest on screen first, each step stated in plan.warnings with its texels per
    pixel, until the atlas fits in 1 MiB (512x256 here)."""
    scene = load_usd(SCENES / "courtyard.usda")
    renderer, frames = shadowed_render(scene, gl_ctx, (64, 36), shadow_budget_mib=1)
    plan = renderer.plan
    assert plan.memory["shadow_atlas"] <= 1 << 20 and plan.atlas_size == (512, 256)
    # the spots' texels are the smallest on screen (they light a little of the view up close); the
    # sun's map, which the plan fits to the view, the next
    assert [s.resolution for s in plan.shadowed] == [128, 64, 64, 128]
    assert len(plan.warnings) == 14 and all("to fit the 1 MiB shadow budget" in w for w in plan.warnings)
    assert plan.warnings[0] == ("/World/Lights/SpotLeft: shadow map lowered from 1024 to 512 to fit the 1 MiB "
                                "shadow budget (0.05 texels per pixel where seen)")
    assert np.all(np.isfinite(frames[1.0]))
    ref = reference(scene, 1.0, 64, 36)
    for s in plan.shadowed:  # coarse maps still shadow the right places
        assert visibility_mismatch(aov(renderer, frames[1.0], s.path), ref.visibility[s.path]).fraction < 0.05
    code = main(["render", str(SCENES / "courtyard.usda"), "-o", str(tmp_path / "f.####.exr"), "--frames", "1",
                 "--width", "32", "--height", "18", "--quiet", "--shadow-budget", "1"])
    err = " ".join(capsys.readouterr().err.split())  # rich wraps long lines
    small = make_plan(scene, [1.0], PlanSettings(width=32, height=18, shadow_budget_bytes=1 << 20), scene.camera())
    assert code == 0 and err.count("to fit the 1 MiB shadow budget") == len(small.warnings) > 10


def test_a_shadow_budget_that_cannot_fit_even_64x64_maps_is_an_error(tmp_path, capsys):
    """Eleven point lights are 66 tiles: at 64^2 they need a 1024x512 atlas (2 MiB) > 1 MiB."""
    scene = load_usd(point_lights(tmp_path, 11))
    with pytest.raises(RenderError, match="even at 64x64"):
        make_plan(scene, [1.0], PlanSettings(width=64, height=64, shadow_budget_bytes=1 << 20), scene.camera())
    code, line = luces(capsys, "render", point_lights(tmp_path, 11), "-o", tmp_path / "f.####.exr", "--quiet",
                       "--width", "32", "--height", "32", "--shadow-budget", "1")
    assert code == 1 and "shadow memory budget" in line and "--shadow-budget" in line


def test_lights_beyond_the_shadow_tile_limit_render_unshadowed_with_a_warning(tmp_path):
    """43 point lights want 258 tiles: the first 42 (252 tiles) keep their shadows."""
    count = MAX_SHADOW_TILES // 6 + 1
    scene = load_usd(point_lights(tmp_path, count))
    plan = make_plan(scene, [1.0], PlanSettings(width=64, height=64), scene.camera())
    assert [s.path for s in plan.shadowed] == [f"/Lamp{i}" for i in range(count - 1)]
    assert sum(s.tiles for s in plan.shadowed) == 6 * (count - 1) <= MAX_SHADOW_TILES
    assert any(w.startswith(f"/Lamp{count - 1}: renders without shadows") and str(MAX_SHADOW_TILES) in w
               for w in plan.warnings)


# -- stress cases ----------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["point", "spot"])
def test_a_light_inside_a_closed_object_lights_nothing_outside(tmp_path, gl_ctx, kind):
    """A lamp inside a closed 1 m cube on the floor: the floor and the cube's outside are dark."""
    cone = {"shaping_cone_angle": 50.0} if kind == "spot" else {}
    lamp = light("SphereLight", "/Lamp", look_at((0.1, 0.6, 0.2), (1.0, 0.0, 1.0)), intensity=50.0, radius=0.05, **cone)
    stage = write_stage(tmp_path, ground(size=12.0), cube("/Shell", (0.0, 0.5, 0.0), 1.0), material(),
                        camera(eye=(3.0, 3.0, 3.0), target=(0.0, 0.3, 0.0)), lamp)
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96))
    pixels, vis = frames[1.0], aov(renderer, frames[1.0], "/Lamp")
    ref = reference(scene, 1.0, 96, 96)
    truth = ref.visibility["/Lamp"]
    floor = floor_hits(ref)
    assert np.all(np.isfinite(pixels)) and np.all(pixels[..., :3] == 0.0) and np.all(ref.beauty[..., :3] == 0.0)
    reached = floor & ~np.isnan(truth)
    assert reached.sum() > 1000 and np.all(truth[reached] == 0.0) and np.all(vis[reached] == 0.0)


def _clipped_by_near(view, box, samples: int = 2000) -> int:
    """Points of ``box`` inside ``view``'s frustum sideways but nearer than its near plane."""
    lo, hi = box
    rng = np.random.default_rng(7)
    points = np.vstack([box_corners(lo, hi), rng.uniform(lo, hi, (samples, 3))])
    clip = np.hstack([points, np.ones((len(points), 1))]) @ view.view_projection.T
    w = clip[:, 3]
    sideways = (w > 0) & (np.abs(clip[:, 0]) <= w) & (np.abs(clip[:, 1]) <= w)
    return int(np.count_nonzero(sideways & (clip[:, 2] < -w)))


@pytest.mark.parametrize("kind", ["point", "spot 80 deg"])
def test_shadow_near_planes_clip_no_caster(kind):
    """Near is set by depth along the view axis, not by distance: a box off a cube face's axis (or
    off a wide spot's) lies at depth d / sqrt(3) of its distance d. Before the fix, near was
    0.9 d, which clipped the roof of a closed box diagonally below a point light."""
    eye = np.array([2.3, 6.7, -1.93])
    boxes = [(np.array([-0.5, 1.0, -0.5]), np.array([0.5, 2.0, 0.5])), (np.array([-5.0, -0.01, -5.0]),
                                                                          np.array([5.0, 0.0, 5.0]))]
    if kind == "point":
        views = cube_views(scene_light(0, Light("/Lamp", SPHERE, Track.constant(translate(eye))), 1.0), boxes, 1024)
    else:
        lamp = Light("/Spot", SPHERE, Track.constant(look_at(eye, (0.0, 1.5, 0.0))), cone_angle=Track.constant(80.0))
        views = [spot_view(scene_light(0, lamp, 1.0), boxes, 1024)]
    assert sum(_clipped_by_near(view, box) for view in views for box in boxes) == 0
    if kind == "point":  # each face's own near: the one looking down sees the roof first, 4.7 m below
        assert views[3].near == pytest.approx(0.9 * (6.7 - 2.0)) and views[0].near < 0.7 * views[3].near


# near 2.475 m (the box's nearest point 5.23 m away, 0.9 of it / sqrt(1 + 2 tan^2) at a 65-texel margin),
# a texel 2 / 1024: 0.1 m reaches 20.7 texels, 0.01 m 2.1, 2 m far past MAX_SOFT_TEXELS
@pytest.mark.parametrize("radius, margin", [(0.01, CUBE_MARGIN_TEXELS), (0.1, 22), (2.0, MAX_SOFT_TEXELS + 1)])
def test_a_pcss_cube_face_keeps_the_margin_its_light_can_use(radius, margin):
    """A PCSS cube face's margin is the widest disk its light can draw, radius / (near x texel)
    texels, plus a bilinear tap (within CUBE_MARGIN_TEXELS and MAX_SOFT_TEXELS + 1): 64 texels on
    a 1024 face coarsened a 1 cm lamp's texels by 13 % for nothing (the closed box below)."""
    eye = np.array([2.3, 6.7, -1.93])
    boxes = [(np.array([-0.5, 1.0, -0.5]), np.array([0.5, 2.0, 0.5]))]
    lamp = scene_light(0, Light("/Lamp", SPHERE, Track.constant(translate(eye)), radius=Track.constant(radius)), 1.0)
    assert cube_margin(1024, lamp, boxes, soft=True) == margin
    assert cube_margin(1024, lamp, boxes, soft=False) == CUBE_MARGIN_TEXELS


def test_a_point_light_outside_a_closed_box_leaves_its_inside_dark(tmp_path, gl_ctx):
    """A lamp diagonally above a closed double-sided box, the camera inside: the inside is in
    shadow (the reference's image is 0) and the shadow AOV agrees with it. With the near-plane bug
    the cube map lost the roof and the whole floor was lit; without the clamp on the casters' slope
    offset (shadow_slope_clamp=False) the walls steep to the lamp are pushed behind the floor they
    stand on, and the floor along them is lit (2.5 % of the pixels)."""
    stage = write_stage(tmp_path, ground(size=12.0),
                        cube("/Room", (0.0, 1.5, 0.0), 1.0, "uniform bool doubleSided = 1"), material(),
                        camera(eye=(0.1, 1.5, 0.2), target=(0.4, 0.0, -1.0)),
                        light("SphereLight", "/Lamp", translate((2.3, 6.7, -1.93)), intensity=2000.0, radius=0.01))
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96))
    ref = reference(scene, 1.0, 96, 96)
    assert np.all(ref.beauty[..., :3] == 0.0)
    m = visibility_mismatch(aov(renderer, frames[1.0], "/Lamp"), ref.visibility["/Lamp"])
    assert m.compared > 3000 and m.fraction < MISMATCH_LIMIT, m
    unclamped, frames = shadowed_render(scene, gl_ctx, (96, 96), shadow_slope_clamp=False)
    assert visibility_mismatch(aov(unclamped, frames[1.0], "/Lamp"), ref.visibility["/Lamp"]).fraction > 2 * m.fraction
    # As PCSS too: its cube faces once kept a 64-texel margin whatever the light's size, whose
    # coarser texels lit the inside corners of 107 pixels (1.6 %; 15 with the margin it needs).
    soft, frames = shadowed_render(scene, gl_ctx, (96, 96), shadow_filter="pcss")
    m = visibility_mismatch(aov(soft, frames[1.0], "/Lamp"), ref.visibility["/Lamp"])
    assert m.compared > 3000 and m.fraction < MISMATCH_LIMIT, m


def test_no_shadow_slope_clamp_on_the_command_line(tmp_path):
    """`luces render --no-shadow-slope-clamp` renders the closed room of the stress suite with the
    unclamped caster offset: more light leaks along its inside corners than by default (EXRs read back)."""
    from renderer.io.exr import read_exr

    from renderer.io.usd_overrides import override_layer

    # one map, as authored before cascades: the plan would split this sun's shadow
    room = tmp_path / "one_map.usda"
    room.write_text(override_layer(load_usd(SCENES / "stress" / "camera_inside_room.usda"),
                                   str(SCENES / "stress" / "camera_inside_room.usda"), {"cascades": 1}, 1))
    lit = {}
    for flags in ([], ["--no-shadow-slope-clamp"]):
        out = tmp_path / ("unclamped" if flags else "default") / "f.####.exr"
        assert main(["render", str(room), "-o", str(out), "--frames", "1", "--width", "64", "--height", "64",
                     "--quiet", *flags]) == 0
        pixels, _ = read_exr(str(out).replace("####", "0001"))
        lit[bool(flags)] = int(np.count_nonzero(pixels[..., :3].max(axis=-1) > 0.0))
    assert 0 < lit[False] and lit[True] > 1.5 * lit[False], lit


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_a_light_coincident_with_a_surface(tmp_path, gl_ctx, kind):
    """A lamp exactly on a wall (x = 0) lighting a floor and a cube: the wall through the light
    neither lights (N.L = 0) nor shadows anything; the cube's shadow is the reference's. On the wall
    itself N.L is 0 up to rounding, so whether a pixel counts as reached is rounding noise on both
    sides (the reference reaches ~20 % of them): there only the radiance, 0, is compared."""
    cone = {"shaping_cone_angle": 70.0} if kind == "spot" else {}
    lamp = light("SphereLight", "/Lamp", look_at((0.0, 1.0, 0.0), (2.0, 0.0, 0.0)), intensity=300.0, radius=0.05,
                 treatAsPoint=True, **cone)
    wall = mesh("/Wall", [(0.0, 0.0, -4.0), (0.0, 0.0, 4.0), (0.0, 3.0, 4.0), (0.0, 3.0, -4.0)], [4], [0, 3, 2, 1])
    stage = write_stage(tmp_path, ground(size=12.0), wall, cube("/Box", (2.0, 0.25, 0.3), 0.5), material(),
                        camera(eye=(6.0, 3.0, 3.0), target=(1.5, 0.3, 0.0)), lamp)
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96))
    pixels, vis = frames[1.0], aov(renderer, frames[1.0], "/Lamp")
    ref = reference(scene, 1.0, 96, 96)
    on_wall = np.zeros(96 * 96, dtype=bool)
    on_wall[ref.hits.pixels[ref.hits.instance == 1]] = True
    on_wall = on_wall.reshape(96, 96)
    assert on_wall.sum() > 500 and np.all(np.isfinite(pixels))
    assert np.abs(pixels[on_wall][:, :3]).max() < 1e-6 and np.abs(ref.beauty[on_wall][:, :3]).max() < 1e-12
    truth = np.where(on_wall, np.nan, ref.visibility["/Lamp"])
    m = visibility_mismatch(vis, truth)
    assert m.fraction < MISMATCH_LIMIT and m.shadowed > 50, m
    open_floor = floor_hits(ref) & (truth == 1.0) & ~edge_band(truth)
    assert open_floor.sum() > 1000 and np.all(vis[open_floor] == 1.0)  # the wall does not shadow the floor
    assert relative_rmse(pixels, ref.beauty) < 0.02


def test_shadows_on_but_no_casters_is_fully_lit(tmp_path, gl_ctx):
    """Every prim opts out of casting: the shadowed light's map is empty and the image is the
    unshadowed reference."""
    opt_out = "bool primvars:luces:castShadows = 0"
    stage = write_stage(tmp_path, ground("/Ground", 12.0, 0.0, "/Mat", opt_out), cube("/Box", (0.0, 0.5, 0.0), 1.0, opt_out),
                        material(), camera(), sun(grazing(60.0, 20.0)),
                        light("SphereLight", "/Lamp", translate((1.0, 2.0, 1.0)), intensity=20.0))
    scene = load_usd(stage)
    renderer, frames = shadowed_render(scene, gl_ctx, (96, 96))
    assert [s.path for s in renderer.plan.shadowed] == ["/Sun", "/Lamp"] and renderer.counters.shadow_passes == 7
    ref = reference(scene, 1.0, 96, 96)
    for path in ("/Sun", "/Lamp"):
        truth, vis = ref.visibility[path], aov(renderer, frames[1.0], path)
        reached = ~np.isnan(truth)
        assert reached.sum() > 3000 and np.all(truth[reached] == 1.0) and np.all(vis[reached] == 1.0)
    assert relative_rmse(frames[1.0], ref.beauty) < 1e-3


def test_more_shadowed_lights_than_the_unrolled_ones_add_up(tmp_path, gl_ctx):
    """Six shadowed lamps and two unshadowed ones: the main pass shades the first four of each group
    at compile-time indices and the rest in a loop (shaders/surface.frag). Together they give the
    sum of the eight single-light frames (relative 1e-4), shadows included."""
    spots = [((x, 2.5, z), 20.0 + 5 * i) for i, (x, z) in enumerate([(-2, -2), (2, -2), (-2, 2), (2, 2), (0, 3), (3, 0)])]
    def lamps(shadowed: bool) -> list[str]:
        return [light("SphereLight", f"/Lamp{i}", translate(pos), intensity=power, radius=0.05, normalize=True,
                      shadow_enable=shadowed) for i, (pos, power) in enumerate(spots)] + \
               [light("SphereLight", f"/Fill{i}", translate(pos), intensity=8.0, radius=0.05, normalize=True,
                      shadow_enable=False) for i, pos in enumerate([(-3.0, 1.5, 0.0), (0.0, 1.5, -3.0)])]
    scene_prims = [ground(size=12.0), cube("/Box", (0.0, 0.5, 0.0), 1.0), material(),
                   camera(eye=(4.0, 5.0, 6.0), target=(0.0, 0.3, 0.0))]
    def frame(folder: Path, *lights: str) -> np.ndarray:
        folder.mkdir()
        scene = load_usd(write_stage(folder, *scene_prims, *lights))
        r = Renderer(scene, RenderSettings(width=64, height=64), ctx=gl_ctx, frames=[1.0])
        defines = r.plan.defines
        return r.frame(1.0)[..., :3].astype(np.float64), defines
    together, defines = frame(tmp_path / "all", *lamps(True))
    assert (defines["SHADOWED_SLOTS"], defines["UNROLLED_SHADOWED"], defines["UNROLLED_LIGHTS"]) == (6, 4, 2)
    singles = sum(frame(tmp_path / f"only{i}", lamp)[0] for i, lamp in enumerate(lamps(True)))
    np.testing.assert_allclose(together, singles, rtol=1e-4, atol=1e-6 * singles.max())
    unshadowed, _ = frame(tmp_path / "unshadowed", *lamps(False))
    darker = together < 0.9 * unshadowed  # the box's six shadows on the ground
    assert darker.any(axis=-1).sum() > 50 and np.all(together <= unshadowed * (1 + 1e-4) + 1e-6)


def far_edge_shift(folder: Path, gl_ctx, shader_folder: Path | None) -> float:
    """A 1 m cube on a 12 m ground lit 40 degrees off the ground's normal from -X, one 256 map: how
    many texels the far edge of its shadow, cast by the cube's top at x = x0 + 0.5 + tan(40 deg),
    lies towards the light from where the reference has it. Across a strip of 6 texels each side of
    the edge, more lit ground than the reference's is the edge moved towards the light. The edge runs
    along the map's rows, so it falls midway between two texel centres whatever the cube's sub-texel
    position, up to half a (ground-projected) texel either way of the true edge: averaged over four
    cubes a quarter of that texel apart, that part cancels and the lookup's own shift is left."""
    shifts = []
    for k in range(4):
        x0 = k * 0.25 * (12.0 / 256) / math.cos(math.radians(40.0))  # about a quarter of a texel on the ground
        (folder / str(k)).mkdir(parents=True)
        stage = write_stage(folder / str(k), ground(size=12.0), cube("/Box", (x0, 0.5, 0.0), 1.0), material(),
                            camera(eye=(x0 + 1.35, 1.4, 1.0), target=(x0 + 1.35, 0.0, 0.0)),
                            sun(grazing(40.0, 180.0), attr("int", "luces:shadow:cascades", 1),
                                attr("int", "luces:shadow:resolution", 256)))
        scene = load_usd(stage)
        size = 128
        renderer = Renderer(scene, RenderSettings(width=size, height=size, aovs=("shadow",)), ctx=gl_ctx,
                            frames=[1.0], shader_folder=shader_folder)
        texel = renderer.plan.frames[0].views[renderer.plan.shadowed[0].index][0].texel_world
        ref = reference(scene, 1.0, size, size)
        hits = ref.hits
        vis = aov(renderer, renderer.frame(1.0), "/Sun").reshape(-1)[hits.pixels]
        truth = ref.visibility["/Sun"].reshape(-1)[hits.pixels]
        x, z = hits.position[:, 0] - (x0 + 0.5 + math.tan(math.radians(40.0))), hits.position[:, 2]
        strip = (hits.instance == 0) & (np.abs(x) < 6 * texel) & (np.abs(z) < 0.4)
        assert strip.sum() > 1000 and truth[strip & (x < -2 * texel)].max() == 0.0
        assert truth[strip & (x > 2 * texel)].min() == 1.0
        shifts.append(float(np.mean(vis[strip] - truth[strip]) * 12))
    return float(np.mean(shifts))


def test_the_depth_margin_moves_no_shadow_edge_towards_the_light(tmp_path, gl_ctx):
    """The lookups' depth margin is taken along the light's ray (ALONG_LIGHT, shaders/include/shadows.glsl):
    a shadow edge lies where the reference has it (measured: +0.06 texel, the four cubes -0.42, -0.10,
    +0.23, +0.55). Lifted along the normal instead (ALONG_LIGHT 0, the margin as it was before), the
    lookup moved sideways and the edge by lift x tan(40 deg), 0.54 texel, towards the light (measured
    +0.60)."""
    shift = far_edge_shift(tmp_path / "shipped", gl_ctx, None)
    assert abs(shift) < 0.15, f"edge {shift:+.2f} texels towards the light"
    old = tmp_path / "along_normal"
    shutil.copytree(ROOT / "shaders", old / "shaders")
    source = old / "shaders" / "include" / "shadows.glsl"
    text = source.read_text()
    assert text.count("const float ALONG_LIGHT = 1.0;") == 1
    source.write_text(text.replace("const float ALONG_LIGHT = 1.0;", "const float ALONG_LIGHT = 0.0;"))
    shift_before = far_edge_shift(tmp_path / "old", gl_ctx, old / "shaders")
    assert shift_before > 0.4, f"edge {shift_before:+.2f} texels towards the light"
