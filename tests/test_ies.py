"""IES profiles (UsdLux ShapingAPI shaping:ies:*; renderer/lighting/ies.py, docs/ies.md).

Hand-made LM-63 files of both versions and every horizontal symmetry are parsed and expanded; bad
files fail naming the file and line. Rendered for real: a point-like light aimed at a Lambertian
floor, with a profile bright in one horizontal quadrant only, lights only that quadrant of the
floor, each pixel within 1% of rho/pi * candela * cos / d^2 (the candela read from the file's own
angles, independently of the table), and the rasterizer matches the ray-cast reference. angleScale
and normalize change the light as UsdLux says; a scene without a profile compiles no IES code.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import assert_close, camera, ground, light, material, plane_points, render, write_stage
from renderer.cli import main
from renderer.errors import SceneError
from renderer.io.json_scene import load_json
from renderer.io.usd import load_usd
from renderer.io.usd_write import write_usd
from renderer.lighting import ies
from renderer.reference import render as reference

RHO = 0.5
POS = np.array([0.3, 2.0, -0.2])
# The light aims down: its -Z is world -Y, its +X world +X, its +Y world -Z.
AIM_DOWN = np.array([[1.0, 0.0, 0.0, POS[0]], [0.0, 0.0, 1.0, POS[1]], [0.0, -1.0, 0.0, POS[2]],
                     [0.0, 0.0, 0.0, 1.0]])
QUADRANT_V = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0]
QUADRANT_H = [0.0, 10.0, 80.0, 90.0, 360.0]


def ies_text(vertical, horizontal, candela, version: str = "2002", multiplier: float = 1.0,
             ballast: float = 1.0, kind: int = 1, tilt: str = "NONE", extra: float = 1.0) -> str:
    """An LM-63 file: header, keywords, TILT, the numeric block, one line per horizontal angle."""
    lines = [f"IESNA:LM-63-{version}", "[TEST] luces hand-made", "[MANUFAC] test_ies.py", f"TILT={tilt}",
             f"1 -1 {multiplier} {len(vertical)} {len(horizontal)} {kind} 2 0.1 0.1 0",
             f"{ballast} {extra} 50", " ".join(f"{v:g}" for v in vertical), " ".join(f"{h:g}" for h in horizontal)]
    lines += [" ".join(f"{c:g}" for c in row) for row in candela]
    return "\n".join(lines) + "\n"


def quadrant_candela(v: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The asymmetric profile at its authored angles: 1000 (1 - v/180) cd at h = 10 and 80, 0 at 0, 90, 360."""
    return np.where((h >= 10.0) & (h <= 80.0), 1000.0 * (1.0 - v / 180.0), 0.0)


def quadrant_file(folder, name: str = "quadrant.ies") -> str:
    v, h = np.meshgrid(QUADRANT_V, QUADRANT_H)
    (folder / name).write_text(ies_text(QUADRANT_V, QUADRANT_H, quadrant_candela(v, h)))
    return name


def authored_candela(vertical, horizontal, candela, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """The file's own bilinear interpolation at (theta, phi) degrees, 0 beyond its vertical angles."""
    vertical, horizontal, candela = (np.asarray(a, dtype=np.float64) for a in (vertical, horizontal, candela))
    out = np.zeros(theta.shape)
    for k in np.ndindex(theta.shape):
        columns = [np.interp(theta[k], vertical, c, left=0.0, right=0.0) for c in candela]
        out[k] = np.interp(phi[k], horizontal, columns)
    return out


# -- parsing ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("version", ["1995", "2002"])
def test_both_versions_parse_to_the_same_candela(version):
    text = ies_text([0, 45, 90], [0, 90, 180], [[10, 20, 30], [40, 50, 60], [70, 80, 90]], version=version,
                    multiplier=2.0, ballast=0.5)
    p = ies.parse(text, "x.ies")
    assert p.version == version
    assert dict(p.keywords)["TEST"] == "luces hand-made"
    np.testing.assert_array_equal(p.vertical, [0, 45, 90])
    np.testing.assert_array_equal(p.horizontal, [0, 90, 180])
    np.testing.assert_allclose(p.candela, np.array([[10, 20, 30], [40, 50, 60], [70, 80, 90]]) * 2.0 * 0.5)
    assert p.symmetry == "bilateral"


def test_numbers_may_wrap_over_lines_and_use_commas():
    text = ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3\n1 1 2 0 0 0 1,1\n100\n0 45\n90\n0\n5 6\n7\n")
    p = ies.parse(text, "x.ies")
    np.testing.assert_array_equal(p.candela, [[5, 6, 7]])


def test_1995_ballast_lamp_factor_applies_and_2002_future_use_does_not():
    args = ([0, 90], [0], [[100, 50]])
    assert ies.parse(ies_text(*args, version="1995", extra=0.5)).peak == pytest.approx(50.0)
    assert ies.parse(ies_text(*args, version="2002", extra=0.5)).peak == pytest.approx(100.0)


def _column(p: ies.IesProfile, phi: float) -> np.ndarray:
    return p.grid()[:, int(round(phi / ies.GRID_STEP))]


@pytest.mark.parametrize("horizontal, mirrors", [
    ([0.0], lambda phi: [0.0]),
    ([0.0, 30.0, 90.0], lambda phi: [phi, 180.0 - phi, 180.0 + phi, 360.0 - phi]),
    ([0.0, 60.0, 180.0], lambda phi: [phi, 360.0 - phi]),
    ([90.0, 150.0, 270.0], lambda phi: [180.0 - phi if phi < 90.0 else phi, (540.0 - phi) % 360.0]),
    ([0.0, 100.0, 250.0, 360.0], lambda phi: [phi]),
], ids=["rotational", "quadrant", "bilateral", "bilateral-90-270", "full"])
def test_horizontal_symmetry_expands_as_lm63_says(horizontal, mirrors):
    vertical = [0.0, 30.0, 60.0, 90.0, 180.0]
    rng = np.random.default_rng(len(horizontal))
    candela = np.round(rng.uniform(10.0, 1000.0, (len(horizontal), len(vertical))), 1)  # as ies_text writes them
    rows = (np.array(vertical) / ies.GRID_STEP).astype(int)
    if horizontal[-1] == 360.0:
        candela[-1] = candela[0]  # 360 is 0
    p = ies.parse(ies_text(vertical, horizontal, candela))
    # The authored angles read their own values ...
    for h, column in zip(horizontal, candela):
        np.testing.assert_allclose(_column(p, h)[rows], column, rtol=1e-12)
    # ... every angle reads what its mirror images in the authored range read ...
    for phi in (0.0, 20.0, 45.0, 75.0, 90.0, 120.0, 170.0, 200.0, 260.0, 300.0, 345.0):
        images = [m % 360.0 for m in mirrors(phi)]
        authored = [m for m in images if horizontal[0] <= m <= horizontal[-1]]
        for m in images:
            np.testing.assert_allclose(_column(p, m), _column(p, authored[0]), rtol=1e-12)
    # ... and between authored angles the table interpolates linearly.
    if len(horizontal) > 1:
        mid = (horizontal[0] + horizontal[1]) / 2
        np.testing.assert_allclose(_column(p, mid)[rows], candela[:2].mean(axis=0), rtol=1e-12)


def test_outside_the_vertical_angles_the_profile_is_dark():
    p = ies.parse(ies_text([90.0, 135.0, 180.0], [0.0], [[100.0, 200.0, 300.0]]))  # an uplight
    column = _column(p, 0.0)
    assert np.all(column[ies.V_GRID < 90.0] == 0.0)
    assert column[ies.V_GRID == 135.0] == pytest.approx(200.0)


@pytest.mark.parametrize("text, line, words", [
    (ies_text([0, 90], [0], [[1, 2]], tilt="INCLUDE"), 4, "TILT=INCLUDE"),
    (ies_text([0, 90], [0], [[1, 2]], tilt="lamp.tlt"), 4, "TILT=lamp.tlt"),
    (ies_text([0, 90], [0], [[1, 2]], kind=2), 5, "type B"),
    (ies_text([0, 90], [0], [[1, 2]], kind=3), 5, "type A"),
    (ies_text([0, 90], [0], [[1, 2]]).replace("0 90\n", "0 abc\n"), 7, "'abc'"),
    (ies_text([0, 90], [0], [[1, 2]]).rsplit("\n", 2)[0], 8, "ends before the candela values"),
    (ies_text([0, 90, 45], [0], [[1, 2, 3]]), 7, "do not increase"),
    (ies_text([0, 90], [0, 120], [[1, 2], [3, 4]]), 8, "0-90, 0-180"),
    (ies_text([0, 90], [0], [[1, -2]]), 9, "negative"),
    (ies_text([0, 90], [0], [[1, 2]]) + "7\n", 10, "follow the candela"),
    ("IESNA:LM-63-2002\n[TEST] x\n1 2 3\n", 1, "no TILT="),
], ids=["tilt-include", "tilt-file", "type-b", "type-a", "not-a-number", "truncated", "decreasing", "bad-range",
        "negative", "trailing", "no-tilt"])
def test_bad_files_name_the_file_and_line(text, line, words):
    with pytest.raises(SceneError) as err:
        ies.parse(text, "bad.ies")
    assert err.value.file == "bad.ies" and err.value.where == f"line {line}", str(err.value)
    assert words in err.value.message and err.value.hint


def test_a_missing_file_names_the_light(tmp_path):
    stage = write_stage(tmp_path, ground(), light("SphereLight", "/L", AIM_DOWN,
                                                  'asset inputs:shaping:ies:file = @nowhere.ies@', intensity=4.0))
    with pytest.raises(SceneError) as err:
        load_usd(stage)
    assert "/L's IES profile" in err.value.message and "nowhere.ies" in err.value.file


# -- angleScale and normalize ------------------------------------------------------------------------

@pytest.mark.parametrize("scale", [0.5, 1.5, -0.5, -2.0])
def test_angle_scale_reads_the_profile_at_the_scaled_vertical_angle(scale):
    vertical = np.arange(0.0, 181.0, 5.0)
    p = ies.parse(ies_text(vertical, [0.0], [1000.0 * np.cos(np.radians(vertical / 2.0))]))
    table = p.table(scale)[:, 0]
    want = scale * ies.V_GRID if scale > 0 else 180.0 + (ies.V_GRID - 180.0) * -scale  # where each angle reads
    theta = ies.V_GRID
    inside = (want >= 0.0) & (want <= 180.0)
    expected = np.interp(ies.scaled_vertical(theta, scale), ies.V_GRID, p.grid()[:, 0], left=0, right=0)
    np.testing.assert_allclose(table, expected, rtol=1e-6, atol=1e-3)
    # the profile's value at v is read at the emission angle v * scale (about 0; about 180 for scale < 0)
    np.testing.assert_allclose(np.interp(want[inside], theta, table), p.grid()[inside, 0], rtol=1e-3, atol=1e-2)
    assert np.all(table[(ies.scaled_vertical(theta, scale) > 180.0) | (ies.scaled_vertical(theta, scale) < 0)] == 0)


def test_normalize_divides_by_the_mean_over_the_sphere_or_hemisphere():
    vertical = np.arange(0.0, 91.0, 2.5)
    down = ies.parse(ies_text(vertical, [0.0], [1000.0 * np.cos(np.radians(vertical))]))
    # a cosine downlight: 1000 cd * integral of cos over the hemisphere (pi sr) / 2 pi sr = 500 cd
    assert down.mean_intensity() == pytest.approx(500.0, rel=1e-3)
    flat = ies.parse(ies_text([0.0, 90.0, 180.0], [0.0], [[800.0, 800.0, 800.0]]))
    assert flat.mean_intensity() == pytest.approx(800.0, rel=1e-9)
    np.testing.assert_allclose(flat.table(normalize=True), 1.0, rtol=1e-6)
    # Normalized, a profile emits as much as the light without it: its mean over 4 pi sr is 1.
    full = ies.parse(ies_text(np.arange(0.0, 181.0, 10.0), [0.0, 90.0, 180.0],
                              np.random.default_rng(3).uniform(0.0, 500.0, (3, 19))))
    assert ies.integrate(full.table(normalize=True).astype(np.float64)) / (4 * math.pi) == pytest.approx(1.0, rel=1e-6)
    assert ies.integrate(full.table().astype(np.float64)) / (4 * math.pi) == pytest.approx(full.mean_intensity())


# -- rendering ----------------------------------------------------------------------------------------

def floor_stage(folder, ies_lines=(), name="scene.usda"):
    """A Lambertian floor under a normalized sphere light of J = 1 (intensity 4) aimed down."""
    return write_stage(folder, ground(), material(diffuse=(RHO,) * 3), camera(eye=(0.0, 5.0, 3.5), target=(0, 0, 0)),
                       light("SphereLight", "/L", AIM_DOWN, "bool treatAsPoint = 1", *ies_lines, intensity=4.0,
                             radius=0.05, normalize=True), name=name)


def light_angles(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertical, horizontal) degrees of the emission towards each floor point in the light's frame
    (-Z world -Y, +X world +X, +Y world -Z), and cos(incidence) / d^2 there."""
    d = points - POS
    dist = np.linalg.norm(d, axis=-1)
    theta = np.degrees(np.arccos(np.clip(-d[..., 1] / dist, -1.0, 1.0)))
    phi = np.degrees(np.arctan2(-d[..., 2], d[..., 0])) % 360.0
    return theta, phi, (-d[..., 1] / dist) / dist ** 2


@pytest.mark.parametrize("angle_scale, normalize", [(0.0, False), (0.7, False), (0.0, True)],
                         ids=["plain", "angle-scale", "normalized"])
def test_an_asymmetric_profile_lands_where_its_angles_say(tmp_path, gl_ctx, angle_scale, normalize):
    quadrant_file(tmp_path)
    lines = ['asset inputs:shaping:ies:file = @quadrant.ies@', f"float inputs:shaping:ies:angleScale = {angle_scale}",
             f"bool inputs:shaping:ies:normalize = {int(normalize)}"]
    stage = floor_stage(tmp_path, lines)
    img, r = render(stage, gl_ctx, size=128)
    points = plane_points(r)
    theta, phi, cos_d2 = light_angles(points)
    v, h = np.meshgrid(QUADRANT_V, QUADRANT_H)
    read_at = ies.scaled_vertical(theta, angle_scale)
    candela = authored_candela(QUADRANT_V, QUADRANT_H, quadrant_candela(v, h), read_at, phi)
    if normalize:
        candela = candela / ies.load(tmp_path / "quadrant.ies").mean_intensity()
    expected = RHO / math.pi * candela * cos_d2
    beauty = img[..., :3].astype(np.float64)
    lit = beauty[..., 0] > 1e-6 * beauty.max()
    # The lit pixels are the quadrant's: 0..90 degrees from the light's +X towards its +Y (world -Z),
    # full from 10 to 80, ramping to 0 at the authored 0 and 90.
    assert lit.sum() > 500
    assert np.all((phi[lit] > 0.0) & (phi[lit] < 90.0)), "light outside the profile's quadrant"
    assert np.all((points[lit][:, 0] > POS[0]) & (points[lit][:, 2] < POS[2]))
    # Away from the quadrant's edges (where a pixel's centre and its ramp disagree), within 1%.
    inner = (phi > 11.0) & (phi < 79.0) & (read_at < 89.0)
    assert inner.sum() > 300
    assert_close(beauty[inner], np.repeat(expected[inner][:, None], 3, axis=1), rtol=0.01, what="IES floor")
    # The rasterizer and the reference evaluate the same table.
    ref = reference(load_usd(stage), 1.0, 128, 128).beauty[..., :3]
    assert_close(beauty[inner], ref[inner].astype(np.float64), rtol=1e-3, what="GL vs reference")
    assert np.abs(beauty - ref).max() <= 2e-3 * beauty.max()


def test_a_scene_without_a_profile_compiles_no_ies_code(tmp_path, gl_ctx):
    _, plain = render(floor_stage(tmp_path), gl_ctx, size=16)
    assert "LIGHT_IES" not in plain.plan.variant.defines()
    quadrant_file(tmp_path)
    _, shaped = render(floor_stage(tmp_path, ['asset inputs:shaping:ies:file = @quadrant.ies@'], "ies.usda"),
                       gl_ctx, size=16)
    assert "LIGHT_IES" in shaped.plan.variant.defines()


def json_scene(folder, ies_object: dict):
    doc = {"version": 1, "meshes": [{"name": "b", "shape": "cube"}], "instances": [{"name": "b", "mesh": "b"}],
           "lights": [{"name": "L", "kind": "sphere", "intensity": 4.0, "normalize": True, "ies": ies_object}],
           "cameras": [{"name": "c", "transform": {"look_at": {"eye": [3, 4, 5], "target": [0, 1, 0]}}}]}
    (folder / "scene.json").write_text(json.dumps(doc))
    return folder / "scene.json"


def test_json_ies_object_and_usd_round_trip(tmp_path):
    quadrant_file(tmp_path)
    json_scene(tmp_path, {"file": "quadrant.ies", "angle_scale": 0.7, "normalize": True})
    scene, _ = load_json(tmp_path / "scene.json")
    settings = scene.lights[0].ies
    assert settings.angle_scale == pytest.approx(0.7) and settings.normalize and settings.profile.symmetry == "none"
    write_usd(scene, tmp_path / "round.usda")
    again = load_usd(tmp_path / "round.usda").lights[0].ies
    assert (again.angle_scale, again.normalize) == (settings.angle_scale, True)
    np.testing.assert_array_equal(again.table(), settings.table())


def test_json_bad_profile_is_a_located_problem(tmp_path):
    (tmp_path / "bad.ies").write_text(ies_text([0, 90], [0], [[1, 2]], kind=2))
    json_scene(tmp_path, {"file": "bad.ies"})
    with pytest.raises(SceneError) as err:
        load_json(tmp_path / "scene.json")
    assert "lights/0/ies/file" in str(err.value) and "line 5" in str(err.value) and "type B" in str(err.value)


def test_validate_and_inspect_name_the_profile(tmp_path, capsys):
    quadrant_file(tmp_path)
    stage = floor_stage(tmp_path, ['asset inputs:shaping:ies:file = @quadrant.ies@',
                                   "float inputs:shaping:ies:angleScale = 0.5"])
    assert main(["validate", str(stage)]) == 0
    out = capsys.readouterr().out
    assert "IES profile of /L: quadrant.ies (LM-63-2002, no symmetry, 10 x 5 angles, peak 1000 cd), " \
           "angleScale 0.5" in out
    assert main(["inspect", str(stage), "--json"]) == 0
    light = json.loads(capsys.readouterr().out)["lights"][0]
    assert light["ies"]["angle_scale"] == 0.5 and light["ies"]["peak_candela"] == 1000.0
    assert main(["inspect", str(stage)]) == 0
    text = capsys.readouterr().out
    assert "IES quadrant.ies" in text and "LIGHT_IES" in text
