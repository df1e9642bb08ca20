"""Signals in real ``python -m renderer.cli render`` processes: SIGINT and SIGTERM at any moment end
with one line ("interrupted"), exit code 130 or 143, no traceback, no temporary files and no lock;
every file under a frame's name is a complete EXR. After kill -9, the next render clears what the
dead one left. Phases of start-up are found by what the process has mapped (/proc/PID/maps):
USD's libraries while the scene loads, Mesa's driver once the GL context exists.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from test_bad_input import _heavy_stage
from renderer.frames import pattern_regex

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--width", "64", "--height", "64", "--quiet"]


def start(scene: Path, pattern: Path, *extra: str) -> subprocess.Popen:
    """A render process with SIGINT's default disposition (shells start background jobs with it
    ignored, and the CLI then leaves it ignored, as programs should)."""
    return subprocess.Popen([sys.executable, "-m", "renderer.cli", "render", str(scene), "-o", str(pattern),
                             "--frames", "1:40", *SMALL, *extra], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for(proc: subprocess.Popen, ready, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None and time.monotonic() < deadline, "the render ended before the moment to signal"
        time.sleep(0.001)


def mapped(proc: subprocess.Popen, library: str):
    def ready() -> bool:
        try:
            return library in Path(f"/proc/{proc.pid}/maps").read_text()
        except OSError:
            return False
    return ready


def frames_written(folder: Path, pattern: Path, at_least: int):
    regex = pattern_regex(str(pattern))
    return lambda: folder.is_dir() and sum(1 for p in folder.iterdir() if regex.match(p.name)) >= at_least


def assert_interrupted(proc: subprocess.Popen, signum: int) -> str:
    stdout, stderr = proc.communicate(timeout=60)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert proc.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr + stdout and len(lines) == 1 and "interrupted" in lines[0], stderr
    return lines[0]


def assert_only_complete_frames(folder: Path, pattern: Path) -> int:
    """Every entry is a whole frame of the pattern (no temporary file, no lock); their count."""
    if not folder.exists():
        return 0
    regex = pattern_regex(str(pattern))
    names = sorted(p.name for p in folder.iterdir())
    assert all(regex.match(n) for n in names), names
    for name in names:
        inp = oiio.ImageInput.open(str(folder / name))
        assert inp is not None, oiio.geterror()
        data = inp.read_image(0, 0, 0, 4, oiio.FLOAT)
        error = inp.geterror()
        inp.close()
        assert data is not None and not error and np.all(np.isfinite(data)), f"{name}: {error}"
    return len(names)


@pytest.mark.parametrize("phase, library", [("loading the scene", "pxr/Tf/_tf"), ("GL start-up", "swrast_dri")])
def test_sigint_during_start_up(tmp_path, phase, library):
    out = tmp_path / "out"
    pattern = out / "shot.####.exr"
    proc = start(_heavy_stage(tmp_path), pattern)
    wait_for(proc, mapped(proc, library))
    proc.send_signal(signal.SIGINT)
    assert assert_interrupted(proc, signal.SIGINT) == "luces render: interrupted (SIGINT)"
    assert assert_only_complete_frames(out, pattern) < 40


def _start_up_seconds() -> float:
    """How long this machine takes to start Python and import ``renderer.cli`` (median of 3)."""
    times = []
    for _ in range(3):
        begin = time.monotonic()
        subprocess.run([sys.executable, "-c", "import renderer.cli"], cwd=REPO, check=True)
        times.append(time.monotonic() - begin)
    return sorted(times)[1]


def test_sigint_as_soon_as_luces_runs(tmp_path):
    """``import renderer`` loads no heavy library, so main's handlers are in place as soon as the
    interpreter has started (before it, a signal is Python's own): a Ctrl-C then, while the
    subcommands' numpy, OpenImageIO and USD still load, is one line."""
    delay = 1.5 * _start_up_seconds()
    proc = start(_heavy_stage(tmp_path), tmp_path / "out" / "shot.####.exr")
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    assert_interrupted(proc, signal.SIGINT)


def test_sigterm_mid_render(tmp_path):
    out = tmp_path / "out"
    pattern = out / "shot.####.exr"
    proc = start(_heavy_stage(tmp_path), pattern)
    wait_for(proc, frames_written(out, pattern, 2))
    proc.send_signal(signal.SIGTERM)
    assert assert_interrupted(proc, signal.SIGTERM) == "luces render: interrupted (SIGTERM)"
    assert 2 <= assert_only_complete_frames(out, pattern) < 40


def test_render_after_kill_9_clears_what_the_dead_one_left(tmp_path):
    out = tmp_path / "out"
    pattern = out / "shot.####.exr"
    scene = _heavy_stage(tmp_path)
    proc = start(scene, pattern)
    wait_for(proc, frames_written(out, pattern, 2))
    proc.kill()
    proc.wait()
    assert (out / ".shot.#.luces.lock").is_file()
    # What kill -9 can leave mid-write, made certain: a temporary frame of the dead process.
    host = subprocess.run([sys.executable, "-c", "from renderer.io.exr import this_host; print(this_host())"],
                          cwd=REPO, capture_output=True, text=True, check=True).stdout.strip()
    (out / f".shot.0039.exr.{proc.pid}@{host}.tmp.exr").write_bytes(b"cut short")

    again = subprocess.run([sys.executable, "-m", "renderer.cli", "render", str(scene), "-o", str(pattern),
                            "--frames", "38:40", *SMALL], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"took over the lock {out / '.shot.#.luces.lock'}" in again.stderr and f"pid {proc.pid}" in again.stderr
    assert "removed 1 temporary files" in again.stderr or "removed 2 temporary files" in again.stderr
    assert assert_only_complete_frames(out, pattern) >= 5
