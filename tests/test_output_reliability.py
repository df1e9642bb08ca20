"""Output you can trust: what ``luces render`` writes under a frame's real name is a complete EXR of
this render, or nothing, and every failure is one line naming the file.

Covers a really full disk (a 200 KiB tmpfs, where OpenEXR writes empty files and reports success)
and the same failure without mount rights (the temporary name linked to /dev/full), output names
taken by folders, fractional frame names, the .exr-only rule, empty and non-finite frame specs,
the sequence lock (live, stale), leftover temporary files, refusing to mix renders, non-finite
frames, and ``luces diff --report`` into a file. Renders are real, on llvmpipe, at 32x32.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import camera, ground, light, material, translate, write_stage
from renderer.cli import main
from renderer.errors import RenderError, UsageError
from renderer.frames import expand_pattern, output_paths, pattern_regex
from renderer.io.exr import read_exr, temp_path, this_host, write_exr
from renderer.io.usd import load_usd
from renderer.frame_loop import RenderSettings, render_sequence
from renderer.scene import Track

SMALL = ["--width", "32", "--height", "32", "--quiet"]


def stage(folder: Path, **kw) -> Path:
    return write_stage(folder, ground(), material(), camera(),
                       light("SphereLight", "/L", translate((0.5, 2.0, 0.3)), intensity=10.0, normalize=True),
                       **{"start": 1.0, "end": 6.0, **kw})


def luces(capsys, *argv) -> tuple[int, str]:
    """``luces`` in-process: (exit code, stderr); never a traceback."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


def error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1, err
    return lines[0]


def frames_in(folder: Path, pattern: str = "f.####.exr") -> list[str]:
    regex = pattern_regex(pattern)
    return sorted(p.name for p in folder.iterdir() if regex.match(p.name)) if folder.is_dir() else []


def assert_clean(folder: Path, pattern: str = "f.####.exr") -> None:
    """Only frames of the pattern, each a complete EXR: no temporary files, no lock."""
    names = sorted(p.name for p in folder.iterdir())
    assert names == frames_in(folder, pattern), names
    for name in names:
        pixels, spec = read_exr(folder / name)  # raises on a truncated or empty file
        assert np.all(np.isfinite(pixels)) and spec.getattribute("luces:frame") is not None, name


# -- writes that fail --------------------------------------------------------------------------

@pytest.fixture
def small_disk(tmp_path):
    """A real 200 KiB file system (tmpfs); skipped only where mounting is not permitted."""
    disk = tmp_path / "disk"
    disk.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(disk)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root and mount rights): {proc.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=True)


def test_full_disk_fails_with_the_reason_and_leaves_only_complete_frames(tmp_path, capsys, small_disk):
    big = ["--float", "--frames", "1:60", "--width", "64", "--height", "64", "--quiet"]  # 19 kB a frame
    code, err = luces(capsys, "render", stage(tmp_path, end=60.0), "-o", small_disk / "f.####.exr", *big)
    line = error_line(err)
    assert code == 1 and str(small_disk) in line and "no space left on device (ENOSPC)" in line, line
    assert "rendered" not in err
    written = frames_in(small_disk)
    assert 1 <= len(written) < 60, written  # the disk filled mid-sequence
    assert_clean(small_disk)
    # Another sequence into what space is left: one line again, and still nothing incomplete.
    code, err = luces(capsys, "render", stage(tmp_path, end=60.0), "-o", small_disk / "g.####.exr", *big)
    assert code == 1 and str(small_disk) in error_line(err)
    every = frames_in(small_disk) + frames_in(small_disk, "g.####.exr")
    assert sorted(p.name for p in small_disk.iterdir()) == sorted(every)
    for name in frames_in(small_disk, "g.####.exr"):
        read_exr(small_disk / name)


def test_a_write_that_silently_fails_is_caught(tmp_path):
    """Without mount rights: the frame's temporary name is a link to /dev/full, so OpenEXR's writes
    fail with ENOSPC while open, write and close all report success (as on a full disk)."""
    target = tmp_path / "f.0001.exr"
    temp_path(target).symlink_to("/dev/full")
    with pytest.raises(RenderError) as info:
        write_exr(target, np.ones((32, 32, 4), np.float32), ["R", "G", "B", "A"], {})
    message = str(info.value)
    assert str(target) in message and "disk full or quota exceeded?" in message, message
    assert list(tmp_path.iterdir()) == []  # no file under the real name, the temporary link removed


def test_write_into_a_path_whose_parent_is_a_file_names_the_reason(tmp_path):
    blocker = tmp_path / "plain-file"
    blocker.write_text("")
    with pytest.raises(RenderError) as info:
        write_exr(blocker / "f.0001.exr", np.ones((8, 8, 4), np.float32), ["R", "G", "B", "A"], {})
    message = str(info.value)
    assert str(blocker / "f.0001.exr") in message and ("ENOTDIR" in message or "Not a directory" in message), message
    assert list(tmp_path.iterdir()) == [blocker]


def test_frame_name_taken_by_a_folder_is_refused_before_rendering(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "f.0002.exr").mkdir(parents=True)
    code, err = luces(capsys, "render", stage(tmp_path), "-o", out / "f.####.exr", "--frames", "1:3", *SMALL)
    line = error_line(err)
    assert code == 1 and str(out / "f.0002.exr") in line and "existing folder" in line
    assert sorted(p.name for p in out.iterdir()) == ["f.0002.exr"]  # nothing rendered, no temp, no lock


# -- names and frame specs ---------------------------------------------------------------------

def test_fractional_frames_get_names_that_never_collide(tmp_path, capsys):
    out = tmp_path / "out"
    code, _ = luces(capsys, "render", stage(tmp_path), "-o", out / "f.####.exr", "--frames", "1.5,2.5,3", *SMALL)
    assert code == 0
    assert frames_in(out) == ["f.0001.500.exr", "f.0002.500.exr", "f.0003.exr"]
    for name, frame in zip(frames_in(out), (1.5, 2.5, 3.0)):
        _, spec = read_exr(out / name)
        assert spec.getattribute("luces:frame") == pytest.approx(frame, abs=1e-9)
        assert float(pattern_regex("f.####.exr").match(name).group(1)) == pytest.approx(frame, abs=1e-9)
    assert_clean(out)
    assert expand_pattern("s.%04d.exr", -1.25).name == "s.-001.250.exr"
    assert expand_pattern("s.####.exr", 12.0).name == "s.0012.exr"


def test_frames_that_round_to_one_name_are_a_usage_error(tmp_path, capsys):
    code, err = luces(capsys, "render", stage(tmp_path), "-o", tmp_path / "o" / "f.####.exr",
                      "--frames", "1,1.0004", *SMALL)
    line = error_line(err)
    assert code == 2 and "f.0001.exr" in line and "1.0004" in line
    assert not (tmp_path / "o").exists()
    with pytest.raises(UsageError):
        output_paths("f.####.exr", [2.0, 2.0002])


def test_output_other_than_exr_is_a_usage_error(tmp_path, capsys):
    code, err = luces(capsys, "render", stage(tmp_path), "-o", tmp_path / "o" / "x.####.png", *SMALL)
    assert code == 2 and "x.####.png" in error_line(err) and ".exr" in error_line(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("spec", ["", " , ", "inf", "nan", "1:inf", "-inf:3", "1:4xnan"])
def test_empty_or_non_finite_frame_specs_are_usage_errors(tmp_path, capsys, spec):
    code, err = luces(capsys, "render", stage(tmp_path), "-o", tmp_path / "o" / "f.####.exr", f"--frames={spec}",
                      *SMALL)
    assert code == 2 and "frame spec" in error_line(err)
    assert not (tmp_path / "o").exists()


def test_a_time_range_with_no_frames_is_an_error(tmp_path, capsys):
    scene = stage(tmp_path, start=10.0, end=2.0)
    code, err = luces(capsys, "render", scene, "-o", tmp_path / "o" / "f.####.exr", *SMALL)
    line = error_line(err)
    assert code == 1 and str(scene) in line and "no frames" in line and "rendered" not in err
    with pytest.raises(UsageError):
        render_sequence(load_usd(scene), [], str(tmp_path / "o" / "f.####.exr"), RenderSettings(32, 32),
                        show_progress=False)
    assert not (tmp_path / "o").exists()


# -- the lock and leftovers --------------------------------------------------------------------

def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_live_lock_stops_a_second_render_naming_the_first(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock = out / ".f.#.luces.lock"
        lock.write_text(json.dumps({"pid": holder.pid, "host": this_host(), "started": "then",
                                    "command": "luces render other.usda"}))
        code, err = luces(capsys, "render", stage(tmp_path), "-o", out / "f.%04d.exr", "--frames", "1", *SMALL)
        line = error_line(err)
        assert code == 1 and f"pid {holder.pid}" in line and this_host() in line and str(lock) in line
        assert sorted(p.name for p in out.iterdir()) == [lock.name]  # its lock left alone, nothing written
    finally:
        holder.kill()
        holder.wait()


def test_stale_lock_and_dead_renders_temp_files_are_cleared_with_a_note(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    dead = _dead_pid()
    (out / ".f.#.luces.lock").write_text(json.dumps({"pid": dead, "host": this_host(), "started": "then",
                                                     "command": "luces render"}))
    (out / f".f.0002.exr.{dead}@{this_host()}.tmp.exr").write_bytes(b"half a frame")
    elsewhere = out / f".f.0003.exr.{dead}@some-other-host.tmp.exr"  # cannot tell: kept
    elsewhere.write_bytes(b"")
    code, err = luces(capsys, "render", stage(tmp_path), "-o", out / "f.####.exr", "--frames", "1:2", *SMALL)
    assert code == 0, err
    assert f"took over the lock {out / '.f.#.luces.lock'}" in err and f"pid {dead}" in err
    assert f"removed 1 temporary files left in {out}" in err
    assert sorted(p.name for p in out.iterdir()) == [elsewhere.name, "f.0001.exr", "f.0002.exr"]


def test_lock_is_released_when_the_render_fails(tmp_path):
    scene = load_usd(stage(tmp_path))
    out = tmp_path / "out"
    with pytest.raises(UsageError):  # fails after the lock is taken: supersample out of range
        render_sequence(scene, [1.0], str(out / "f.####.exr"), RenderSettings(32, 32, supersample=99),
                        show_progress=False)
    assert list(out.iterdir()) == []


# -- mixing renders ----------------------------------------------------------------------------

def test_frames_of_another_render_are_refused_unless_overwrite(tmp_path, capsys):
    scene, out = stage(tmp_path), tmp_path / "out"
    assert luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1:6", *SMALL)[0] == 0
    before = {n: (out / n).read_bytes() for n in frames_in(out)}

    bigger = ["--width", "48", "--height", "48", "--quiet"]
    code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1:3", *bigger)
    line = error_line(err)
    assert code == 1 and "6 existing frames" in line and "32x32" in line and "--overwrite" in line
    assert {n: (out / n).read_bytes() for n in frames_in(out)} == before  # untouched

    code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1:2", "--aov", "Z", *SMALL)
    assert code == 1 and "channels" in error_line(err) and "Z" in error_line(err)
    code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1", "--shadow-filter", "hard",
                      *SMALL)
    assert code == 1 and "shadow_filter" in error_line(err)

    code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1:3", "--overwrite", *bigger)
    assert code == 0 and "warning: 3 frames of f.####.exr" in err and "f.0004.exr" in err
    sizes = [read_exr(out / n)[0].shape[:2] for n in frames_in(out)]
    assert sizes == [(48, 48)] * 3 + [(32, 32)] * 3

    code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "4:6", *SMALL)
    assert code == 1  # 1:3 are now of the other kind


def test_same_settings_rerender_of_part_of_a_sequence_is_quiet(tmp_path, capsys):
    scene, out = stage(tmp_path), tmp_path / "out"
    assert luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1:4", *SMALL)[0] == 0
    code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "2:3", *SMALL)
    assert code == 0 and "warning" not in err
    assert_clean(out)


# -- non-finite frames, diff --report ----------------------------------------------------------

@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")  # the light block's float32
def test_frame_with_non_finite_pixels_is_not_written_and_names_the_light(tmp_path, gl_ctx):
    """Exposure 200 is finite in float64 (10 * 2^200 W/sr) but beyond float32: the shader gets inf."""
    scene = load_usd(stage(tmp_path))
    scene.lights[0] = replace(scene.lights[0], exposure=Track.sampled([2.0, 3.0], [0.0, 200.0]))
    out = tmp_path / "out"
    with pytest.raises(RenderError) as info:
        render_sequence(scene, [1.0, 2.0, 3.0], str(out / "f.####.exr"), RenderSettings(32, 32),
                        show_progress=False, ctx=gl_ctx)
    message = str(info.value)
    assert "frame 3 holds NaN or inf" in message and "/L" in message and "float32" in message, message
    assert frames_in(out) == ["f.0001.exr", "f.0002.exr"]
    assert_clean(out)


def test_diff_report_into_an_existing_file_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert luces(capsys, "render", stage(tmp_path), "-o", out / "f.####.exr", "--frames", "1", *SMALL)[0] == 0
    report = tmp_path / "report.html"
    report.write_text("an old report")
    code, err = luces(capsys, "diff", out / "f.####.exr", out / "f.####.exr", "--report", report, "-q")
    line = error_line(err)
    assert code == 2 and str(report) in line and "folder" in line
    assert report.read_text() == "an old report"
    assert os.access(report, os.F_OK) and not (tmp_path / "report.html" / "img").exists()


def test_debug_shows_the_traceback_as_well_as_the_line(tmp_path, capsys):
    code = main(["--debug", "render", str(stage(tmp_path)), "-o", str(tmp_path / "x.####.png"), *SMALL])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" in err and "UsageError" in err
    assert err.strip().splitlines()[-1].startswith("luces render: error: output pattern")
