"""luces diff on real EXR files: idiff's numbers, thresholds and exit codes, NaN, metadata, the report."""
from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import OpenImageIO
import pytest

from renderer.cli import main
from renderer.tools.diff import Thresholds, diff_sequences, find_sequence
from renderer.io.exr import write_exr
from renderer.tools.tonemap import to_display

W, H = 32, 24
RGBA = ["R", "G", "B", "A"]
IDIFF = Path(OpenImageIO.__file__).parent / "bin" / "idiff"
CHROMIUM = Path("/usr/bin/chromium")


def gradient(frame: int = 1) -> np.ndarray:
    """A smooth RGBA frame that changes with the frame number, values in [0, 1.5]."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    img = np.empty((H, W, 4), np.float32)
    img[..., 0] = x / W * 1.5
    img[..., 1] = y / H
    img[..., 2] = 0.25 + 0.05 * frame
    img[..., 3] = 1.0
    return img


def write_sequence(folder: Path, frames: dict[int, np.ndarray], half: bool = True,
                   metadata: dict | None = None, name: str = "shot.{:04d}.exr") -> str:
    folder.mkdir(parents=True, exist_ok=True)
    for f, img in frames.items():
        write_exr(folder / name.format(f), img, RGBA[: img.shape[2]], metadata or {}, half)
    return str(folder / name.replace("{:04d}", "####"))


def halfed(img: np.ndarray) -> np.ndarray:
    return img.astype(np.float16).astype(np.float64)


def run_diff(*args: str) -> int:
    return main(["diff", *args, "-q"])


def test_identical_sequences_exit_0(tmp_path, capsys):
    frames = {f: gradient(f) for f in (1, 2, 3)}
    ref = write_sequence(tmp_path / "ref", frames)
    test = write_sequence(tmp_path / "test", frames)
    assert main(["diff", ref, test, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["code"] == 0 and [f["frame"] for f in data["frames"]] == [1.0, 2.0, 3.0]
    for f in data["frames"]:
        assert f["status"] == "ok" and f["max_error"] == 0.0 and f["rmse"] == 0.0
        assert f["psnr"] is None            # infinite PSNR is written as null
        assert f["flip"] == 0.0


def test_one_pixel_change_found_at_its_pixel_and_frame(tmp_path, capsys):
    ref_frames = {f: gradient(f) for f in (1, 2, 3)}
    test_frames = {f: img.copy() for f, img in ref_frames.items()}
    test_frames[2][5, 7, 1] += 0.3          # y=5, x=7, channel G of frame 2
    ref = write_sequence(tmp_path / "ref", ref_frames)
    test = write_sequence(tmp_path / "test", test_frames)
    result = diff_sequences(ref, test, show_progress=True)
    assert "diff 3/3 frame 3 ok" in capsys.readouterr().err  # plain progress lines when not a TTY
    assert result.code == 2
    assert [f.status for f in result.frames] == ["ok", "fail", "ok"]
    f2 = result.frames[1]
    expected = abs(halfed(test_frames[2])[5, 7, 1] - halfed(ref_frames[2])[5, 7, 1])
    assert f2.max_pixel == (7, 5, "G")
    assert f2.max_error == pytest.approx(expected, rel=1e-12)
    assert f2.fail_pixels == 1 and f2.fail_share == pytest.approx(1 / (W * H))
    assert f2.mean_error == pytest.approx(expected / (W * H * 4), rel=1e-9)
    assert f2.rmse == pytest.approx(math.sqrt(expected ** 2 / (W * H * 4)), rel=1e-9)
    assert f2.flip > 0.0
    assert result.worst_first()[0] is f2
    assert run_diff(ref, test) == 2


def test_per_channel_numbers_match_closed_forms(tmp_path):
    ref_img = np.full((H, W, 4), 0.5, np.float32)
    test_img = ref_img.copy()
    test_img[..., 2] += 0.25                # every B value off by exactly 0.25 (exact in half)
    ref = write_sequence(tmp_path / "ref", {1: ref_img})
    test = write_sequence(tmp_path / "test", {1: test_img})
    f = diff_sequences(ref, test, show_progress=False).frames[0]
    c = 0.25
    assert f.mean_error == pytest.approx(c / 4) and f.rmse == pytest.approx(c / 2)
    assert f.psnr == pytest.approx(20 * math.log10(1.0 / (c / 2)))
    assert f.rel_mse == pytest.approx(c * c / (0.5 ** 2 + 0.01) / 4)
    b = {ch.name: ch for ch in f.per_channel}["B"]
    assert (b.max_error, b.mean_error, b.rmse) == pytest.approx((c, c, c))
    assert b.psnr == pytest.approx(20 * math.log10(1.0 / c))
    assert b.rel_mse == pytest.approx(c * c / (0.5 ** 2 + 0.01))
    assert b.fail_share == 1.0 and b.max_pixel == (0, 0)
    assert {ch.name: ch.max_error for ch in f.per_channel if ch.name != "B"} == {"R": 0, "G": 0, "A": 0}


def _idiff(ref: Path, test: Path, *options: str) -> tuple[int, dict]:
    run = subprocess.run([str(IDIFF), "-v", *options, str(ref), str(test)], capture_output=True, text=True,
                         timeout=60)
    out = run.stdout
    m = re.search(r"Max error\s+=\s+(\S+) @ \((\d+), (\d+), (\w+)\)", out)
    over = re.findall(r"(\d+) pixels \(\S+%\) over (\S+)", out)
    return run.returncode, {
        "mean": float(re.search(r"Mean error = (\S+)", out).group(1)),
        "rms": float(re.search(r"RMS error = (\S+)", out).group(1)),
        "psnr": float(re.search(r"Peak SNR = (\S+)", out).group(1)),
        "max": float(m.group(1)), "at": (int(m.group(2)), int(m.group(3)), m.group(4)),
        "nwarn": int(over[0][0]), "nfail": int(over[1][0]),
    }


@pytest.fixture(scope="module")
def noisy_pair(tmp_path_factory):
    """An HDR pair (peak 2.6, so idiff's PSNR peak is not 1) with noise and one large error."""
    folder = tmp_path_factory.mktemp("idiff")
    rng = np.random.default_rng(7)
    ref = rng.random((H, W, 4), dtype=np.float32) * np.float32(2.5)
    test = ref + rng.normal(0.0, 0.01, ref.shape).astype(np.float32)
    test[9, 21, 0] += 0.6
    write_exr(folder / "ref.exr", ref, RGBA, {}, True)
    write_exr(folder / "test.exr", test, RGBA, {}, True)
    return folder / "ref.exr", folder / "test.exr"


CASES = [  # (our options, idiff options, exit code both give)
    ([], [], 2),
    (["--fail", "0.01", "--failpercent", "90", "--warn", "0.01"], ["-fail", "0.01", "-failpercent", "90", "-warn", "0.01"], 1),
    (["--fail", "0.01", "--failpercent", "90", "--hardfail", "0.3"], ["-fail", "0.01", "-failpercent", "90", "-hardfail", "0.3"], 2),
    (["--fail", "0.01", "--failrelative", "0.02"], ["-fail", "0.01", "-failrelative", "0.02"], 2),
    (["--fail", "1", "--warn", "1"], ["-fail", "1", "-warn", "1"], 0),
]


@pytest.mark.parametrize("ours, theirs, code", CASES)
def test_numbers_and_exit_codes_agree_with_idiff(noisy_pair, ours, theirs, code):
    ref, test = noisy_pair
    idiff_code, expected = _idiff(ref, test, *theirs)
    assert idiff_code == code
    assert run_diff(str(ref), str(test), *ours) == code
    opts = dict(zip(ours[::2], ours[1::2]))
    names = {"--fail": "fail", "--failpercent": "fail_percent", "--hardfail": "hard_fail",
             "--failrelative": "fail_relative", "--warn": "warn"}
    f = diff_sequences(ref, test, Thresholds(**{names[k]: float(v) for k, v in opts.items()}),
                       show_progress=False).frames[0]
    # idiff prints 6 significant digits
    assert f.mean_error == pytest.approx(expected["mean"], rel=1e-5)
    assert f.rmse == pytest.approx(expected["rms"], rel=1e-5)
    assert f.psnr == pytest.approx(expected["psnr"], rel=1e-5)
    assert f.max_error == pytest.approx(expected["max"], rel=1e-5)
    assert f.max_pixel == expected["at"] == (21, 9, "R")
    assert (f.warn_pixels, f.fail_pixels) == (expected["nwarn"], expected["nfail"])


def test_warn_exit_1_even_where_idiff_skips_its_warn_test(noisy_pair):
    """idiff 3.x passes a pair with errors over -warn but none over -fail (its allowfailures check
    comes first); we report the warning. The idiff half of this pins the documented difference."""
    ref, test = noisy_pair
    assert _idiff(ref, test, "-fail", "1", "-warn", "0.01")[0] == 0
    assert run_diff(str(ref), str(test), "--fail", "1", "--warn", "0.01") == 1
    assert run_diff(str(ref), str(test), "--fail", "1", "--warn", "1") == 0


def test_size_mismatch_exit_3(tmp_path):
    ref = write_sequence(tmp_path / "ref", {1: gradient()})
    test = write_sequence(tmp_path / "test", {1: gradient()[:20]})
    result = diff_sequences(ref, test, show_progress=False)
    assert result.code == 3 and result.frames[0].problems == [f"resolution {W}x{H} vs {W}x20"]
    assert run_diff(ref, test) == 3
    rgb = write_sequence(tmp_path / "rgb", {1: gradient()[..., :3]})
    channels = diff_sequences(ref, rgb, show_progress=False).frames[0]
    assert channels.code == 3 and channels.problems == ["channels R,G,B,A vs R,G,B"]
    assert channels.max_error == 0.0 and channels.channels == ("R", "G", "B")  # common channels still compared


def test_missing_and_unreadable_frames_exit_4(tmp_path):
    ref = write_sequence(tmp_path / "ref", {f: gradient(f) for f in (1, 2, 3)})
    test = write_sequence(tmp_path / "test", {f: gradient(f) for f in (1, 3)})
    result = diff_sequences(ref, test, show_progress=False)
    assert result.code == 4 and [f.status for f in result.frames] == ["ok", "missing", "ok"]
    assert result.frames[1].problems == ["no test frame"]
    assert run_diff(ref, test) == 4
    (tmp_path / "test" / "shot.0002.exr").write_bytes(b"not an exr at all")
    broken = diff_sequences(ref, test, show_progress=False).frames[1]
    assert broken.code == 4 and "shot.0002.exr" in broken.problems[0]
    assert run_diff(ref, str(tmp_path / "nowhere.####.exr")) == 4
    assert run_diff(str(tmp_path / "ref" / "shot.0001.exr"), str(tmp_path / "none.exr")) == 4


def test_nan_and_inf_are_counted_and_never_pass(tmp_path):
    clean = gradient()
    nan = clean.copy()
    nan[3, 4, 0] = np.nan
    inf = clean.copy()
    inf[6, 8, 2] = np.inf
    ref = write_sequence(tmp_path / "ref", {1: clean, 2: clean, 3: nan})
    test = write_sequence(tmp_path / "test", {1: nan, 2: inf, 3: nan})
    result = diff_sequences(ref, test, Thresholds(fail=1.0, warn=1.0), show_progress=False)
    one, two, three = result.frames
    assert one.code == 2 and one.nonfinite_mismatch == 1
    assert {c.name: c.nan for c in one.per_channel}["R"] == (0, 1)
    assert two.code == 2 and {c.name: c.inf for c in two.per_channel}["B"] == (0, 1)
    assert three.code == 1 and three.nonfinite_shared == 1 and three.nonfinite_mismatch == 0
    assert one.max_error == 0.0  # the finite values agree; the NaN is reported apart
    assert "1 pixels with NaN/inf on one side only" in one.problems
    assert run_diff(ref, test, "--fail", "1", "--warn", "1") == 2


def test_metadata_differences_are_reported(tmp_path):
    cam = np.eye(4)
    moved = np.eye(4)
    moved[0, 3] = 0.5
    settings = {"width": 32, "height": 24, "shadow_resolution": 1024}
    img = halfed(gradient()).astype(np.float32)  # the same pixels in a half and a float file
    ref = write_sequence(tmp_path / "ref", {1: img}, metadata={
        "worldToCamera": cam, "luces:settings": json.dumps(settings), "luces:version": "0.1.0"})
    test = write_sequence(tmp_path / "test", {1: img}, half=False, metadata={
        "worldToCamera": moved, "luces:settings": json.dumps(dict(settings, shadow_resolution=512)),
        "luces:version": "0.1.0"})
    f = diff_sequences(ref, test, show_progress=False).frames[0]
    diffs = {d.key: (d.ref, d.test) for d in f.metadata}
    assert set(diffs) == {"format", "worldToCamera", "luces:settings.shadow_resolution"}
    assert diffs["format"] == ("half", "float")
    assert diffs["luces:settings.shadow_resolution"] == (1024, 512)
    assert np.allclose(np.reshape(diffs["worldToCamera"][1], (4, 4)).T, moved)
    assert f.code == 0  # metadata alone does not fail a frame


def test_sources_patterns_folders_and_single_images(tmp_path):
    frames = {f: gradient(f) for f in (1, 2)}
    write_sequence(tmp_path / "a", frames)
    write_sequence(tmp_path / "b", frames, name="other_v2.{:04d}.exr")
    assert list(find_sequence(tmp_path / "a").files) == [1.0, 2.0]
    assert list(find_sequence(str(tmp_path / "a" / "shot.%04d.exr")).files) == [1.0, 2.0]
    assert list(find_sequence(tmp_path / "b").files) == [1.0, 2.0]
    assert run_diff(str(tmp_path / "a" / "shot.0002.exr"), str(tmp_path / "a")) == 0  # same name in folder
    write_sequence(tmp_path / "a", frames, name="beauty.{:04d}.exr")
    assert main(["diff", str(tmp_path / "a"), str(tmp_path / "b")]) == 2  # two sequences: usage error
    assert run_diff(str(tmp_path / "a" / "beauty.####.exr"), str(tmp_path / "b")) == 0


@pytest.fixture
def report(tmp_path):
    """A two-frame diff report: frame 1 identical, frame 2 with a 4x4 block off by 0.5 in R."""
    green = np.zeros((H, W, 4), np.float32)
    green[..., 1] = 1.0
    green[..., 3] = 1.0
    changed = green.copy()
    changed[10:14, 10:14, 0] = 0.5
    ref = write_sequence(tmp_path / "ref", {1: green, 2: green})
    test = write_sequence(tmp_path / "test", {1: green, 2: changed})
    assert main(["diff", ref, test, "--report", str(tmp_path / "report"), "-q"]) == 2
    return tmp_path / "report", green, changed


def test_report_is_self_contained_with_difference_exrs(report):
    folder, green, changed = report
    page = (folder / "index.html").read_text()
    links = re.findall(r'(?:src|href)="([^"]+)"', page)
    assert len(links) == 1 + 2 * 5       # plot; per frame ref, test, diff, FLIP thumbnails and the EXR link
    for link in links:
        assert not link.startswith(("/", "http", "file:")) and (folder / link).is_file()
    buf = OpenImageIO.ImageBuf(str(folder / "exr" / "diff.2.exr"))
    diff = np.asarray(buf.get_pixels(OpenImageIO.FLOAT))
    assert tuple(buf.spec().channelnames) == tuple(RGBA)
    assert np.array_equal(diff, (changed - green))  # 0.5 is exact in half
    assert page.index('id="frame-2"') < page.index('id="frame-1"')  # worst first


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium package is not installed")
def test_report_opens_in_headless_chromium_and_shows_its_images(report, tmp_path):
    folder, green, _ = report
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'chromium'}", "--window-size=1200,1600"]
    url = (folder / "index.html").resolve().as_uri()
    dom = subprocess.run([str(CHROMIUM), *flags, "--dump-dom", url], capture_output=True, text=True,
                         timeout=120).stdout
    assert 'data-images="9/9"' in dom and 'data-errors="0"' in dom
    shot = tmp_path / "shot.png"
    subprocess.run([str(CHROMIUM), *flags, f"--screenshot={shot}", url], capture_output=True, timeout=120,
                   check=True)
    pixels = np.asarray(OpenImageIO.ImageBuf(str(shot)).get_pixels(OpenImageIO.UINT8))[..., :3].astype(int)
    expected = to_display(green[..., :3])[0, 0].astype(int)        # the green thumbnails, tone mapped
    match = np.all(np.abs(pixels - expected) <= 2, axis=-1).sum()
    thumb = 256 * 256 * H // W
    assert match >= 3 * thumb * 0.95   # frame 2's ref, frame 1's ref and test, at least, are on screen
