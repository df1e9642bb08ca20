"""Tone mapping against its formulas, and luces preview of real EXR sequences and a real USD stage."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from renderer.cli import main
from renderer.io.exr import write_exr
from renderer.tools.preview import LABEL_HEIGHT, SHEET_BACKGROUND, SHEET_GAP, terminal_image, terminal_size
from renderer.tools.tonemap import filmic, resize, srgb_encode, to_display

W, H = 32, 24
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def srgb_byte(v: float) -> int:
    encoded = 12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055
    return round(min(max(encoded, 0.0), 1.0) * 255)


def hable(x: float) -> float:
    a, b, c, d, e, f = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30
    return (x * (a * x + c * b) + d * e) / (x * (a * x + b) + d * f) - e / f


def test_srgb_clamp_matches_the_transfer_function():
    values = np.array([[[0.0, 0.5, 1.0], [2.0, 0.002, 0.25]]])
    out = to_display(values, curve="srgb")
    assert out.tolist() == [[[0, 188, 255], [255, srgb_byte(0.002), srgb_byte(0.25)]]]
    assert srgb_byte(0.002) == round(12.92 * 0.002 * 255) == 7
    assert to_display(values * 0.5, exposure=1.0, curve="srgb").tolist() == out.tolist()


def test_filmic_is_hables_curve():
    for x in (0.0, 0.18, 1.0, 3.0):
        expected = srgb_byte(hable(2.0 * x) / hable(11.2))
        assert to_display(np.full((1, 1, 3), x))[0, 0, 0] == expected
    assert to_display(np.full((1, 1, 3), 0.18))[0, 0, 0] == 100   # mid grey, for the docs
    assert filmic(np.array([5.6, 50.0])).tolist() == [1.0, 1.0]     # white point 11.2 / bias 2
    ramp = filmic(np.linspace(0, 6, 200))
    assert np.all(np.diff(ramp) >= 0)
    assert srgb_encode(np.array([0.0031308]))[0] == pytest.approx(12.92 * 0.0031308)


def test_nonfinite_pixels_are_magenta():
    img = np.zeros((1, 3, 3))
    img[0, 0, 1] = np.nan
    img[0, 1, 2] = np.inf
    assert to_display(img).tolist() == [[[255, 0, 255], [255, 0, 255], [0, 0, 0]]]


def frame_image(f: int) -> np.ndarray:
    """Constant colour per frame, so tone-mapped pixels have closed forms."""
    img = np.empty((H, W, 4), np.float32)
    img[...] = (0.1 * f, 0.5, 1.0 - 0.1 * f, 1.0)
    return img


@pytest.fixture
def sequence(tmp_path) -> str:
    for f in range(1, 6):
        write_exr(tmp_path / f"shot.{f:04d}.exr", frame_image(f), ["R", "G", "B", "A"], {}, half=False)
    return str(tmp_path / "shot.####.exr")


def read_png(path: Path) -> np.ndarray:
    buf = oiio.ImageBuf(str(path))
    return np.asarray(buf.get_pixels(oiio.UINT8))


def test_preview_of_a_sequence_writes_tone_mapped_pngs(sequence, tmp_path):
    assert main(["preview", sequence, "-o", str(tmp_path / "one.png"), "-q"]) == 0
    first = read_png(tmp_path / "one.png")
    assert first.shape == (H, W, 3)
    assert np.array_equal(first, to_display(frame_image(1)[..., :3]))
    assert main(["preview", sequence, "--frames", "2:4", "--curve", "srgb", "--exposure", "1",
                 "-o", str(tmp_path / "p.####.png"), "-q"]) == 0
    for f in (2, 3, 4):
        expected = [srgb_byte(2 * v) for v in frame_image(f)[0, 0, :3]]
        assert read_png(tmp_path / f"p.{f:04d}.png")[0, 0].tolist() == expected
    assert not (tmp_path / "p.0005.png").exists()
    assert main(["preview", sequence, "--frames", "9", "-q"]) == 2   # not in the sequence: usage error


def test_contact_sheet_layout_and_labels(sequence, tmp_path):
    out = tmp_path / "sheet.png"
    assert main(["preview", sequence, "--sheet", "--tile", "32", "-o", str(out), "-q"]) == 0
    sheet = read_png(out)
    columns, rows = 3, 2                         # ceil(sqrt(5)) columns
    cell_w, cell_h = W + SHEET_GAP, H + LABEL_HEIGHT + SHEET_GAP
    assert sheet.shape == (rows * cell_h + SHEET_GAP, columns * cell_w + SHEET_GAP, 3)
    for i in range(5):
        y, x = SHEET_GAP + (i // columns) * cell_h, SHEET_GAP + (i % columns) * cell_w
        assert np.array_equal(sheet[y:y + H, x:x + W], to_display(frame_image(i + 1)[..., :3]))
        label = sheet[y + H:y + H + LABEL_HEIGHT, x:x + W]
        assert (label > 150).any()               # the frame number is drawn
    y, x = SHEET_GAP + cell_h, SHEET_GAP + 2 * cell_w   # the sixth cell is empty
    assert (sheet[y:y + cell_h - SHEET_GAP, x:x + W] == SHEET_BACKGROUND).all()


def test_animated_gif_has_every_frame_at_its_rate(sequence, tmp_path):
    out = tmp_path / "anim.gif"
    assert main(["preview", sequence, "--animate", "--fps", "12.5", "-o", str(out), "-q"]) == 0
    inp = oiio.ImageInput.open(str(out))
    assert inp.spec().getattribute("FramesPerSecond") == (100, 8)    # GIF delays are whole 1/100 s
    n = 0
    while inp.seek_subimage(n, 0):
        pixels = inp.read_image(oiio.UINT8)[..., :3].astype(int)
        expected = to_display(frame_image(n + 1)[..., :3]).astype(int)
        assert np.abs(pixels - expected).mean() < 12        # 256-colour palette with dithering
        n += 1
    inp.close()
    assert n == 5
    assert main(["preview", sequence, "--animate", "-o", str(tmp_path / "anim.webp"), "-q"]) == 2


def test_terminal_output_has_the_expected_size(sequence, capsys):
    assert terminal_size(W, H, 20) == (20, 16)       # 24 * 20 / 32 = 15 pixel rows, rounded up to even
    assert terminal_size(W, H, 500) == (W, H)          # never wider than the image
    assert main(["preview", sequence, "--term", "--term-width", "20", "-q"]) == 0
    out = capsys.readouterr().out
    lines = out.rstrip("\n").split("\n")
    assert len(lines) == 8
    assert all(ANSI.sub("", line) == "\u2580" * 20 for line in lines)
    colour = to_display(frame_image(1)[..., :3])[0, 0]
    cells = re.findall(r"\x1b\[38;2;(\d+);(\d+);(\d+)m\x1b\[48;2;(\d+);(\d+);(\d+)m", out)
    assert len(cells) == 20 * 8
    assert all([int(v) for v in c] == colour.tolist() * 2 for c in cells)
    gradient = np.linspace(0, 1, 4 * 3, dtype=np.float32).reshape(4, 1, 3).repeat(2, axis=1)
    art = terminal_image(gradient, 2, curve="srgb")
    first = [int(v) for v in re.findall(r"\d+", art.split("\n")[0])[:10]]
    top, bottom = to_display(gradient[0:1, :1], curve="srgb"), to_display(gradient[1:2, :1], curve="srgb")
    assert first == [38, 2, *top[0, 0].tolist(), 48, 2, *bottom[0, 0].tolist()]


def test_resize_is_a_box_filter():
    img = np.arange(16, dtype=np.float32).reshape(4, 4, 1)
    assert resize(img, 2)[..., 0].tolist() == [[2.5, 4.5], [10.5, 12.5]]


def _stage(path: Path) -> None:
    from pxr import Gf, Usd, UsdGeom, UsdLux

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(3)
    quad = UsdGeom.Mesh.Define(stage, "/World/Quad")
    quad.CreatePointsAttr([(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)])
    quad.CreateFaceVertexCountsAttr([4])
    quad.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateIntensityAttr(2.0)
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 3))
    stage.GetRootLayer().Save()


def test_preview_of_a_scene_renders_small(tmp_path):
    scene = tmp_path / "quad.usda"
    _stage(scene)
    out = tmp_path / "scene.png"
    assert main(["preview", str(scene), "--width", "40", "-o", str(out), "-q"]) == 0
    # USD's default apertures 20.955 x 15.2908 mm: 40 px wide -> round(29.19) = 29 px high
    assert read_png(out).shape == (round(40 * 15.2908 / 20.955), 40, 3)
    sheet = tmp_path / "scene_sheet.png"
    assert main(["preview", str(scene), "--sheet", "--tile", "40", "--width", "40", "-o", str(sheet), "-q"]) == 0
    assert read_png(sheet).shape[1] == 2 * (40 + SHEET_GAP) + SHEET_GAP   # 3 frames: 2 columns
