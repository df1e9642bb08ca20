"""Bad input through the real ``luces render`` command: one clear line and an exit code, never a
traceback; repaired input renders without NaN; an interrupted render leaves only complete frames.

Most cases call ``renderer.cli.main`` in-process (stderr through capsys); the exit codes and the
absence of tracebacks are also checked in real subprocesses, and the interrupted renders are
real processes sent SIGINT or SIGKILL while they write.
"""
from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import (assert_close, attr, box_mesh, camera, ground, light, material, mesh, plane_points,
                      point_irradiance, prim, translate, write_stage)
from renderer.cli import main
from renderer.frames import pattern_regex
from renderer.io.exr import read_exr
from renderer.io.usd import load_usd
from renderer.frame_loop import MAX_RESOLUTION, Renderer, RenderSettings

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--width", "64", "--height", "64", "--quiet"]
POS = (0.5, 2.0, 0.3)


def lit_ground(folder: Path, *extra: str, ground_prim: str | None = None, **kw) -> Path:
    return write_stage(folder, ground_prim or ground(), material(), camera(),
                       light("SphereLight", "/L", translate(POS), intensity=10.0, normalize=True), *extra, **kw)


def luces(capsys, *argv: str) -> tuple[int, str]:
    """Run ``luces`` in-process: (exit code, stderr)."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def one_line_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1, err
    return lines[0]


def test_missing_file(tmp_path, capsys):
    code, err = luces(capsys, "render", tmp_path / "nowhere.usda", "-o", tmp_path / "out" / "f.####.exr", *SMALL)
    line = one_line_error(err)
    assert code == 1 and str(tmp_path / "nowhere.usda") in line and "not found" in line
    assert not (tmp_path / "out").exists()


def test_invalid_usd_syntax(tmp_path, capsys):
    bad = tmp_path / "broken.usda"
    bad.write_text('#usda 1.0\ndef Mesh "X"\n{\n    point3f[] points = [(0, 0, 0)\n')
    code, err = luces(capsys, "render", bad, "-o", tmp_path / "f.####.exr", *SMALL)
    line = one_line_error(err)
    assert code == 1 and str(bad) in line and "cannot read USD" in line


def test_stage_without_renderable_geometry(tmp_path, capsys):
    stage = write_stage(tmp_path, camera(), light("SphereLight", "/L", translate(POS), intensity=10.0),
                        prim("Xform", "/Empty"))
    code, err = luces(capsys, "render", stage, "-o", tmp_path / "f.####.exr", *SMALL)
    line = one_line_error(err)
    assert code == 1 and str(stage) in line and "no renderable geometry" in line


NON_FINITE = {
    "light-intensity-nan": (lambda: [light("SphereLight", "/Bad", translate(POS), intensity=math.nan)],
                            "/Bad", "inputs:intensity"),
    "light-color-inf": (lambda: [light("SphereLight", "/Bad", translate(POS), color=(1.0, math.inf, 1.0))],
                        "/Bad", "inputs:color"),
    "light-radius-inf": (lambda: [light("SphereLight", "/Bad", translate(POS), radius=math.inf)],
                         "/Bad", "inputs:radius"),
    "cone-angle-nan": (lambda: [light("SphereLight", "/Bad", translate(POS), shaping_cone_angle=math.nan)],
                       "/Bad", "inputs:shaping:cone:angle"),
    "light-translate-nan": (lambda: [light("SphereLight", "/Bad", translate((0.0, math.nan, 0.0)))],
                            "/Bad", "xformOp"),
    "mesh-points-inf": (lambda: [mesh("/BadMesh", [(0, 0, 0), (1, 0, 0), (0, math.inf, 1)], [3], [0, 1, 2])],
                        "/BadMesh", "points"),
    "mesh-normals-nan": (lambda: [mesh("/BadMesh", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [3], [0, 1, 2],
                                       attr("normal3f[]", "normals", [(0.0, math.nan, 0.0)] * 3))],
                         "/BadMesh", "normals"),
    "material-diffuse-nan": (lambda: [material("/BadMat", diffuse=(math.nan, 0.5, 0.5)),
                                      mesh("/Bound", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [3], [0, 1, 2],
                                           material_path="/BadMat")],
                             "/BadMat/S", "inputs:diffuseColor"),
}


@pytest.mark.parametrize("case", list(NON_FINITE))
def test_non_finite_attribute_names_prim_and_attribute(tmp_path, capsys, case):
    prims, where, attribute = NON_FINITE[case]
    stage = lit_ground(tmp_path, *prims())
    code, err = luces(capsys, "render", stage, "-o", tmp_path / "f.####.exr", *SMALL)
    line = one_line_error(err)
    assert code == 1 and where in line and attribute in line and "NaN or inf" in line
    assert not list(tmp_path.glob("f.*.exr"))


@pytest.mark.parametrize("prim, reason", [
    ('def Sphere "Huge"\n{\n    double radius = 1e39\n}', "too large"),
    ('def Cube "Huge"\n{\n    double3 xformOp:scale = (1e39, 1, 1)\n'
     '    uniform token[] xformOpOrder = ["xformOp:scale"]\n}', "xformOp"),
], ids=["radius", "scale"])
def test_geometry_too_large_for_float32_is_refused(tmp_path, capsys, prim, reason):
    """A finite radius or scale of 1e39 would reach the GL as inf (and an empty or NaN frame)."""
    stage = lit_ground(tmp_path, prim)
    code, err = luces(capsys, "render", stage, "-o", tmp_path / "f.####.exr", *SMALL)
    line = one_line_error(err)
    assert code == 1 and "/Huge" in line and reason in line and "32-bit" in line
    assert not list(tmp_path.glob("f.*.exr"))


def test_degenerate_triangles_and_zero_normals_render_without_nan(tmp_path, capsys, gl_ctx):
    """The ground quad plus a triangle with a repeated corner, one with three collinear corners and
    a zero-area quad; one vertex normal is zero. Repaired or dropped, the rest is the closed form."""
    s = 50.0
    points = [(-s, 0, -s), (-s, 0, s), (s, 0, s), (s, 0, -s), (-s, 0, 0)]  # 4 lies between 0 and 1
    counts = [4, 3, 3, 4]
    indices = [0, 1, 2, 3, 0, 0, 2, 0, 4, 1, 4, 4, 4, 4]
    normals = [(0, 1, 0), (0, 1, 0), (0, 0, 0), (0, 1, 0), (0, 1, 0)]
    ground_prim = mesh("/Ground", points, counts, indices,
                       attr("normal3f[]", "normals", [tuple(map(float, n)) for n in normals])
                       + ' (\n    interpolation = "vertex"\n)')
    stage = lit_ground(tmp_path, ground_prim=ground_prim)
    out = tmp_path / "out" / "f.####.exr"
    code, err = luces(capsys, "render", stage, "-o", out, "--frames", "1", "--float", *SMALL)
    assert code == 0, err
    text = " ".join(err.split())
    assert "degenerate" in text and "zero-length normals" in text
    img, _ = read_exr(tmp_path / "out" / "f.0001.exr")
    assert np.all(np.isfinite(img))
    rays = Renderer(load_usd(stage), RenderSettings(width=64, height=64), ctx=gl_ctx)
    expected = 0.5 / math.pi * point_irradiance(plane_points(rays), POS, [2.5] * 3)
    assert_close(img[..., :3].astype(np.float64), expected)


def test_unsupported_prim_type_warns_once_and_is_skipped(tmp_path, capsys):
    points = attr("point3f[]", "points", [(0.0, 1.0, 0.0), (1.0, 1.0, 0.0)])
    stage = lit_ground(tmp_path, prim("Points", "/Dots", points), prim("Points", "/MoreDots", points),
                       prim("FancyNewThing", "/Thing"))
    out = tmp_path / "f.####.exr"
    code, err = luces(capsys, "render", stage, "-o", out, "--frames", "1", *SMALL)
    assert code == 0, err
    text = " ".join(err.split())
    assert text.count("unsupported prim type Points") == 1 and "/Dots" in text
    assert text.count("unsupported prim type FancyNewThing") == 1
    assert (tmp_path / "f.0001.exr").is_file()


def test_output_folder_that_cannot_be_written(tmp_path, capsys):
    """Tests run as root, so permissions do not stop writes: the folder's parent is a file."""
    (tmp_path / "plain-file").write_text("")
    folder = tmp_path / "plain-file" / "renders"
    code, err = luces(capsys, "render", lit_ground(tmp_path), "-o", folder / "f.####.exr", *SMALL)
    line = one_line_error(err)
    assert code == 1 and str(folder) in line and "cannot write" in line


@pytest.mark.parametrize("flag, value", [("--width", MAX_RESOLUTION + 1), ("--height", 20000), ("--width", 0)])
def test_resolution_outside_the_limit(tmp_path, capsys, flag, value):
    size = {"--width": "64", "--height": "64", flag: str(value)}
    code, err = luces(capsys, "render", lit_ground(tmp_path), "-o", tmp_path / "f.####.exr", "--quiet",
                      "--width", size["--width"], "--height", size["--height"])
    line = one_line_error(err)
    assert code == 2 and flag.strip("-") in line and str(MAX_RESOLUTION) in line
    assert not list(tmp_path.glob("f.*.exr"))


def _cli(*argv: str) -> list[str]:
    return [sys.executable, "-m", "renderer.cli", *map(str, argv)]


@pytest.mark.parametrize("case", ["missing", "syntax", "nan"])
def test_errors_in_a_real_process(tmp_path, case):
    """A real ``python -m renderer.cli``: exit code 1, one error line, no traceback (USD's own
    diagnostics included)."""
    if case == "missing":
        scene = tmp_path / "nowhere.usda"
    elif case == "syntax":
        scene = tmp_path / "broken.usda"
        scene.write_text('#usda 1.0\ndef Mesh "X" {\n    point3f[] points = [(0, 0, 0)\n')
    else:
        scene = lit_ground(tmp_path, light("SphereLight", "/Bad", translate(POS), intensity=math.nan))
    proc = subprocess.run(_cli("render", scene, "-o", tmp_path / "f.####.exr", *SMALL), cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert len([ln for ln in proc.stderr.splitlines() if ln.strip()]) == 1, proc.stderr
    assert str(scene) in proc.stderr


def _heavy_stage(folder: Path) -> Path:
    """A 40-frame shot whose three shadowed lights move every frame (so every frame re-renders its
    shadow cube maps and takes tens of milliseconds even at 64x64)."""
    lights = []
    for i, (x0, x1) in enumerate([(-2.0, 2.0), (2.0, -2.0), (0.0, 1.0)]):
        moves = attr("double3", "xformOp:translate", {1.0: (x0, 2.0, i - 1.0), 40.0: (x1, 2.5, 1.0 - i)}) \
            + '\nuniform token[] xformOpOrder = ["xformOp:translate"]'
        lights.append(light("SphereLight", f"/L{i}", None, moves, intensity=30.0, normalize=True))
    box = mesh("/Box", *box_mesh((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5)))
    return write_stage(folder, ground(), material(), camera(), box, *lights, start=1.0, end=40.0)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_render_leaves_only_complete_frames(tmp_path, sig):
    out = tmp_path / "out"
    pattern = str(out / "shot.####.exr")
    # A shell starts background jobs with SIGINT ignored, and children inherit that: give the CLI
    # the default disposition, as an interactive terminal would, whatever launched pytest.
    proc = subprocess.Popen(_cli("render", _heavy_stage(tmp_path), "-o", pattern, "--frames", "1:40", *SMALL),
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    named = pattern_regex(pattern)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and sum(1 for p in out.iterdir() if named.match(p.name)) >= 2:
            break
        time.sleep(0.002)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)

    finished = sorted(p for p in out.iterdir() if named.match(p.name))
    assert 2 <= len(finished) < 40, f"the signal should land mid-sequence ({len(finished)} frames written)"
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "interrupted" in stderr and "Traceback" not in stderr, stderr
    else:
        assert proc.returncode == -signal.SIGKILL
    for path in finished:
        inp = oiio.ImageInput.open(str(path))
        assert inp is not None, f"{path.name}: {oiio.geterror()}"
        spec = inp.spec()
        data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        error = inp.geterror()
        inp.close()
        assert data is not None and not error, f"{path.name} is incomplete: {error}"
        assert data.shape == (64, 64, 4) and np.all(np.isfinite(data)) and np.all(data[..., 3] == 1.0), path.name
        assert spec.getattribute("luces:frame") == float(named.match(path.name).group(1))
    # SIGINT cleans up; after kill -9 anything else is a temporary file (which must not look like a
    # frame of the pattern) or the sequence lock, both cleared by the next render.
    others = [p.name for p in out.iterdir() if not named.match(p.name)]
    if sig == signal.SIGINT:
        assert others == [], others
    assert all(name.startswith(".") and ("tmp" in name or name.endswith(".luces.lock")) for name in others), others
