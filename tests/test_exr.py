"""EXR output through OpenImageIO: pixels and metadata survive the round trip, writes are atomic.

Float files must read back bit-exact; half files within half precision (relative rounding error
2^-11 for normal numbers). Matrices follow OpenEXR's Imath convention: stored as row vectors, so
a column-vector matrix M reads back as M transposed.
"""
from __future__ import annotations

import hashlib
import json

import numpy as np
import OpenImageIO as oiio
import pytest

import renderer
from conftest import camera, ground, light, material, translate, write_stage
from renderer.errors import RenderError
from renderer.gl.context import renderer_string
from renderer.io.exr import BackgroundWriter, read_exr, write_exr
from renderer.io.usd import load_usd
from renderer.frame_loop import Renderer, RenderSettings, render_sequence
from renderer.scene.camera import projection_matrix, view_matrix
from renderer.scene.frame import camera_state

HALF_EPS = 2.0 ** -11  # half's unit roundoff (11-bit significand)
RGBA = ["R", "G", "B", "A"]


def pixels(seed: int = 0, shape=(64, 96, 4)) -> np.ndarray:
    """Scene-linear values: negative, tiny and large, as an unclamped renderer produces them."""
    rng = np.random.default_rng(seed)
    values = rng.uniform(-2.0, 2.0, shape) * 10.0 ** rng.integers(-4, 4, shape)
    return values.astype(np.float32)


def matrix(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-3.0, 3.0, (4, 4))


def metadata() -> dict:
    return {"worldToCamera": matrix(1), "worldToNDC": matrix(2), "luces:frame": 12.5,
            "luces:settings": json.dumps({"width": 96, "height": 64}), "luces:version": renderer.__version__,
            "luces:sceneHash": "0123456789abcdef", "luces:tiles": 7}


def check_metadata(spec, expected: dict) -> None:
    for key, value in expected.items():
        got = spec.getattribute(key)
        if isinstance(value, np.ndarray):
            stored = np.asarray(got, dtype=np.float64).reshape(4, 4)
            np.testing.assert_allclose(stored.T, value, rtol=1e-6, atol=1e-6, err_msg=key)  # float32 matrix
            p = np.array([0.3, -1.2, 2.0, 1.0])
            np.testing.assert_allclose(p @ stored, value @ p, rtol=1e-5, err_msg=f"{key} as row vectors")
        elif isinstance(value, float):
            assert got == pytest.approx(value, rel=1e-7), key
        else:
            assert got == value, key
    assert spec.getattribute("compression") == "zip"


def test_float_round_trip_is_exact(tmp_path):
    data, path = pixels(), tmp_path / "frame.0001.exr"
    write_exr(path, data, RGBA, metadata(), half=False)
    back, spec = read_exr(path)
    assert back.dtype == np.float32 and back.shape == data.shape
    assert np.array_equal(back, data)
    assert list(spec.channelnames) == RGBA and spec.format.basetype == oiio.FLOAT
    check_metadata(spec, metadata())


def test_half_round_trip_keeps_half_precision(tmp_path):
    data, path = pixels(1), tmp_path / "frame.0001.exr"
    data = np.clip(data, -60000.0, 60000.0)  # half's largest finite value is 65504
    write_exr(path, data, RGBA, metadata(), half=True)
    back, spec = read_exr(path)
    assert spec.format.basetype == oiio.HALF
    err = np.abs(back.astype(np.float64) - data)
    assert np.all(err <= HALF_EPS * np.abs(data) + 2.0 ** -25), float(np.max(err / (np.abs(data) + 1e-30)))
    assert np.array_equal(back, data.astype(np.float16).astype(np.float32))  # round to nearest, as numpy
    check_metadata(spec, metadata())


def test_extra_channels_keep_their_names(tmp_path):
    """AOV channels come back under their names (EXR stores channels sorted by name, so the order
    of the extra channels is the file's, not the writer's)."""
    data = pixels(2, (64, 64, 6))
    names = RGBA + ["shadow.Sun", "shadow.Bulb"]
    write_exr(tmp_path / "aov.exr", data, names, {}, half=False)
    back, spec = read_exr(tmp_path / "aov.exr")
    read_names = list(spec.channelnames)
    assert read_names[:4] == RGBA and sorted(read_names) == sorted(names)
    for i, name in enumerate(names):
        assert np.array_equal(back[..., read_names.index(name)], data[..., i]), name


def test_write_leaves_only_the_finished_file(tmp_path):
    write_exr(tmp_path / "frame.0001.exr", pixels(), RGBA, {}, half=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame.0001.exr"]


def test_failed_write_raises_and_leaves_nothing(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a regular file where the output folder should be")
    with pytest.raises(RenderError) as info:
        write_exr(blocker / "frame.0001.exr", pixels(), RGBA, {}, half=True)
    assert "frame.0001.exr" in str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not-a-folder"]


def test_background_writer_writes_every_frame_and_reports_errors(tmp_path):
    frames = {tmp_path / f"f.{i:04d}.exr": pixels(i) for i in range(1, 6)}
    writer = BackgroundWriter(max_pending=2)
    for path, data in frames.items():
        writer.submit(path, data, RGBA, {"luces:frame": float(path.name[2:6])}, half=False)
    writer.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in frames)
    for path, data in frames.items():
        back, spec = read_exr(path)
        assert np.array_equal(back, data) and spec.getattribute("luces:frame") == float(path.name[2:6])

    bad = tmp_path / "file"
    bad.write_text("")
    writer = BackgroundWriter()
    writer.submit(bad / "f.0001.exr", pixels(), RGBA, {})
    with pytest.raises(RenderError):
        writer.close()
    assert not [p for p in tmp_path.iterdir() if "tmp" in p.name]


@pytest.mark.parametrize("half", [False, True], ids=["float", "half"])
def test_rendered_sequence_round_trip(tmp_path, gl_ctx, half):
    """render_sequence writes what Renderer.frame returns, with the metadata DESIGN.md lists."""
    stage = write_stage(tmp_path, ground(), material(), camera(),
                        light("SphereLight", "/L", translate((0.5, 2.0, 0.3)), intensity=10.0, normalize=True))
    scene = load_usd(stage)
    settings = RenderSettings(width=64, height=48, half=half)
    result = render_sequence(scene, [1.0, 2.0], str(tmp_path / "out" / "shot.####.exr"), settings,
                             show_progress=False, ctx=gl_ctx)
    assert [p.name for p in result.files] == ["shot.0001.exr", "shot.0002.exr"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["shot.0001.exr", "shot.0002.exr"]

    direct = Renderer(scene, RenderSettings(width=64, height=48, half=half), ctx=gl_ctx).frame(2.0)
    back, spec = read_exr(tmp_path / "out" / "shot.0002.exr")
    expected = direct.astype(np.float16).astype(np.float32) if half else direct
    assert back.shape == (48, 64, 4) and np.array_equal(back, expected)

    cam = camera_state(scene.camera(), 2.0)
    view = view_matrix(cam)
    check_metadata(spec, {
        "worldToCamera": view, "worldToNDC": projection_matrix(cam, 64 / 48) @ view, "luces:frame": 2.0,
        "luces:scene": str(stage), "luces:sceneHash": hashlib.sha256(stage.read_bytes()).hexdigest()[:16],
        "luces:version": renderer.__version__, "luces:glRenderer": renderer_string(gl_ctx)})
    settings_back = json.loads(spec.getattribute("luces:settings"))
    assert (settings_back["width"], settings_back["height"], settings_back["half"]) == (64, 48, half)


@pytest.mark.parametrize("intensity, fits", [(10.0, True), (1e9, False)], ids=["fits", "overflows"])
def test_half_read_back_is_the_float_frame_rounded(tmp_path, gl_ctx, intensity, fits):
    """The GL's float-to-half readback (what half EXRs are written from) rounds as numpy and OpenEXR
    do; a frame with values beyond half's range comes back as float32 so that it can be written as
    float."""
    stage = write_stage(tmp_path, ground(), material(), camera(),
                        light("SphereLight", "/L", translate((0.5, 2.0, 0.3)), intensity=intensity, normalize=True))
    r = Renderer(load_usd(stage), RenderSettings(width=64, height=48), ctx=gl_ctx)
    full = r.frame(1.0)
    halved = r.read_back(half=True)
    if fits:
        assert halved.dtype == np.float16 and np.array_equal(halved, full.astype(np.float16))
        assert np.all(np.isfinite(halved))
    else:
        assert np.abs(full).max() > 65504.0
        assert halved.dtype == np.float32 and np.array_equal(halved, full)
