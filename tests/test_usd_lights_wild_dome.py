"""Dome maps of any shape and format (renderer/lighting/envmap.py): 1x1, 128x128, 4:1, a mirrored
ball, an angular map and a vertical cross each render; a 1x1 map is a constant; a missing map is a
warning, the same in ``luces render`` and ``luces validate``, and an error under ``--strict``.

Renders go through ``renderer.load`` (the CLI's path) on the albedo-1 unit sphere of
tests/test_sh_render.py, so every normal direction is seen."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import light
from renderer import load
from renderer.cli import main
from renderer.frame_loop import Renderer, RenderSettings
from renderer.lighting import envmap, sh
from test_sh_render import sphere_stage, texture, write_exr

SIZE = 48


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("LUCES_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def sky(d: np.ndarray) -> np.ndarray:
    """A smooth, asymmetric environment: brighter up and towards +X, tinted along Z."""
    return np.stack([1.0 + 0.6 * d[..., 1] + 0.3 * d[..., 0], 0.8 + 0.4 * d[..., 1],
                     0.6 + 0.3 * d[..., 2] + 0.2 * d[..., 0]], axis=-1)


def latlong_of(fn, h: int, w: int) -> np.ndarray:
    """A lat-long map of ``fn`` at pixel centres, in renderer/lighting/sh.py's convention, any size."""
    theta = (np.arange(h) + 0.5) * math.pi / h
    phi = math.pi - (np.arange(w) + 0.5) * 2 * math.pi / w
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return fn(np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], axis=-1))


def disc(n: int) -> tuple[np.ndarray, np.ndarray]:
    y, x = np.meshgrid(1 - (np.arange(n) + 0.5) / n * 2, (np.arange(n) + 0.5) / n * 2 - 1, indexing="ij")
    return x, y


def mirrored_ball_of(fn, n: int) -> np.ndarray:
    """A chrome ball photographed orthographically from +Z (looking along -Z): the direction each
    image point reflects, d = v - 2 (v.n) n with v = (0, 0, -1)."""
    x, y = disc(n)
    nz = np.sqrt(np.clip(1.0 - x * x - y * y, 0.0, 1.0))
    normal = np.stack([x, y, nz], axis=-1)
    d = np.array([0.0, 0.0, -1.0]) + 2.0 * nz[..., None] * normal
    return fn(d / np.linalg.norm(d, axis=-1, keepdims=True))


def angular_of(fn, n: int) -> np.ndarray:
    x, y = disc(n)
    r = np.hypot(x, y)
    theta = np.clip(r, 0.0, 1.0) * math.pi
    ux, uy = np.where(r > 0, x / np.maximum(r, 1e-12), 0.0), np.where(r > 0, y / np.maximum(r, 1e-12), 0.0)
    return fn(np.stack([ux * np.sin(theta), uy * np.sin(theta), -np.cos(theta)], axis=-1))


def render_rgb(stage: Path, ctx, strict: bool = False) -> tuple[np.ndarray, list[str]]:
    scene = load(stage, strict=strict)
    r = Renderer(scene, RenderSettings(width=SIZE, height=SIZE), ctx=ctx)
    return r.frame(1.0)[..., :3].astype(np.float64), scene.warnings


def dome_stage(folder: Path, name: str, pixels: np.ndarray | None, *lines: str, **inputs) -> Path:
    folder = folder / name
    folder.mkdir()
    body = [texture(write_exr(folder / f"{name}.exr", pixels))] if pixels is not None else []
    return sphere_stage(folder, light("DomeLight", "/Dome", None, *body, *lines, **inputs))


def close(a: np.ndarray, b: np.ndarray, rtol: float) -> None:
    lit = b > 1e-3 * b.max()
    assert lit.mean() > 0.1, "the sphere must be lit"
    err = np.abs(a - b)[lit] / b[lit]
    assert err.max() <= rtol, f"worst relative error {err.max():.3g} > {rtol:g}"
    assert np.all(np.abs(a - b)[~lit] <= 1e-3 * b.max())


def test_one_pixel_map_is_a_constant(tmp_path, gl_ctx):
    c = np.array([0.8, 0.5, 0.3])
    one, warnings = render_rgb(dome_stage(tmp_path, "one", c.reshape(1, 1, 3)), gl_ctx)
    constant, _ = render_rgb(dome_stage(tmp_path, "constant", None, color=tuple(c)), gl_ctx)
    close(one, constant, 1e-5)
    assert not [w for w in warnings if "/Dome" in w], warnings  # a constant is no guess


@pytest.mark.parametrize("h, w", [(128, 128), (32, 128)], ids=["128x128", "4:1"])
def test_latlong_of_any_size_renders_as_its_2_to_1_resampling(tmp_path, gl_ctx, h, w):
    odd, warnings = render_rgb(dome_stage(tmp_path, "odd", latlong_of(sky, h, w)), gl_ctx)
    rows = max(h, w // 2)
    assert envmap.read_environment(tmp_path / "odd" / "odd.exr").latlong.shape == (rows, 2 * rows, 3)
    exact, _ = render_rgb(dome_stage(tmp_path, "exact", latlong_of(sky, rows, 2 * rows)), gl_ctx)
    close(odd, exact, 2e-3)  # bilinear resampling of a smooth map: well under 1%
    noted = [x for x in warnings if x.startswith("/Dome:")]
    assert len(noted) == 1 and f"{w}x{h}, not 2:1: read as lat-long and resampled to {2 * rows}x{rows}" in noted[0]


@pytest.mark.parametrize("fmt, make", [("mirroredBall", mirrored_ball_of), ("angular", angular_of)])
def test_probe_formats_render_as_the_same_environment_in_latlong(tmp_path, gl_ctx, fmt, make):
    probe, warnings = render_rgb(dome_stage(tmp_path, "probe", make(sky, 128),
                                            f'token inputs:texture:format = "{fmt}"'), gl_ctx)
    exact, _ = render_rgb(dome_stage(tmp_path, "exact", latlong_of(sky, 128, 256)), gl_ctx)
    close(probe, exact, 0.01)  # the ball's rim is squeezed (few pixels for the whole back); the rest resamples
    assert not [w for w in warnings if w.startswith("/Dome:")]


def cross_of(fn, f: int) -> np.ndarray:
    """A vertical cross drawn by folding: each face's pixel directions from its axis and image axes."""
    image = np.zeros((4 * f, 3 * f, 3))
    s = (np.arange(f) + 0.5) / f * 2 - 1
    t, u = np.meshgrid(s, s, indexing="ij")
    for (col, row), axis, right, down in envmap._CROSS:
        p = np.asarray(axis, float) + u[..., None] * np.asarray(right, float) + t[..., None] * np.asarray(down, float)
        image[row * f:(row + 1) * f, col * f:(col + 1) * f] = fn(p / np.linalg.norm(p, axis=-1, keepdims=True))
    return image


def test_vertical_cross_unfolds_a_cube(tmp_path, gl_ctx):
    f = 32
    cross = cross_of(lambda d: d, f)  # the directions themselves, so the layout shows
    # the documented faces: -Z in the middle, +Y above it, +X right, -X left, -Y below, +Z at the bottom
    for (col, row), axis in (((1, 1), (0, 0, -1)), ((1, 0), (0, 1, 0)), ((2, 1), (1, 0, 0)),
                             ((0, 1), (-1, 0, 0)), ((1, 2), (0, -1, 0)), ((1, 3), (0, 0, 1))):
        centre = cross[row * f + f // 2, col * f + f // 2]
        assert np.dot(centre / np.linalg.norm(centre), axis) > 0.99, (col, row)
    # folded, the cross is continuous across each of its five inner edges
    middle = slice(f, 2 * f)
    for a, b in ((cross[f - 1, middle], cross[f, middle]), (cross[2 * f - 1, middle], cross[2 * f, middle]),
                 (cross[3 * f - 1, middle], cross[3 * f, middle]), (cross[middle, f - 1], cross[middle, f]),
                 (cross[middle, 2 * f - 1], cross[middle, 2 * f])):
        assert np.abs(a - b).max() < 2.5 / f
    latlong = envmap.to_latlong(cross_of(sky, f), "cubeMapVerticalCross")
    assert latlong.shape == (2 * f, 4 * f, 3)
    assert np.abs(latlong - sky(sh.latlong_directions(2 * f, 4 * f))).max() < 0.01
    rendered, warnings = render_rgb(dome_stage(tmp_path, "cross", cross_of(sky, f)), gl_ctx)  # 3:4: automatic
    exact, _ = render_rgb(dome_stage(tmp_path, "exact", latlong_of(sky, 64, 128)), gl_ctx)
    close(rendered, exact, 0.01)
    assert not [w for w in warnings if w.startswith("/Dome:")]


def test_a_cross_that_is_not_3_to_4_is_refused(tmp_path):
    path = write_exr(tmp_path / "wide.exr", np.ones((16, 64, 3)))
    with pytest.raises(Exception, match="cubeMapVerticalCross map is 3:4.*64x16"):
        envmap.read_environment(path, "cubeMapVerticalCross", where="/Dome")


def test_missing_map_warns_alike_in_render_and_validate(tmp_path, gl_ctx, capsys):
    folder = tmp_path / "missing"
    folder.mkdir()
    lost = sphere_stage(folder, light("DomeLight", "/Dome", None, texture("nowhere.exr"), color=(0.5, 0.25, 1.0)))
    rendered, warnings = render_rgb(lost, gl_ctx)
    constant, _ = render_rgb(dome_stage(tmp_path, "constant", None, color=(0.5, 0.25, 1.0)), gl_ctx)
    close(rendered, constant, 1e-6)  # the dome's colour and intensity alone
    [warning] = [w for w in warnings if "nowhere.exr" in w]
    assert "not found: the dome lights with its colour and intensity alone" in warning

    out = tmp_path / "out" / "f.####.exr"
    assert main(["render", str(lost), "-o", str(out), "--width", "16", "--height", "16", "--quiet"]) == 0
    said = capsys.readouterr()
    assert main(["validate", str(lost)]) == 0
    checked = capsys.readouterr().out
    render_text, validate_text = " ".join((said.out + said.err).split()), " ".join(checked.split())
    assert " ".join(warning.split()) in render_text and " ".join(warning.split()) in validate_text

    for command in (["render", str(lost), "-o", str(out), "--quiet", "--overwrite"], ["validate", str(lost)]):
        assert main(command + ["--strict"]) == 1
        text = capsys.readouterr()
        assert "nowhere.exr not found" in text.out + text.err and "Traceback" not in text.err
