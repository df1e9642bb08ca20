"""``luces render --resume``: after a render killed with SIGKILL, a resumed render renders only the
missing frames, leaves the finished ones untouched, and replaces (naming them) frames that another
job made. Real processes, real EXRs."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from conftest import camera, ground, light, material, write_stage
from renderer.cli import main
from renderer.frames import pattern_regex
from renderer.io.exr import read_exr

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--width", "64", "--height", "64", "--quiet"]
SCENE = REPO / "scenes" / "courtyard_small.json"


def frames_in(folder: Path) -> list[str]:
    regex = pattern_regex("f.####.exr")
    return sorted(p.name for p in folder.iterdir() if regex.match(p.name)) if folder.is_dir() else []


def luces(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


def test_resume_after_kill_renders_only_the_missing_frames(tmp_path, capsys):
    out = tmp_path / "out"
    pattern = out / "f.####.exr"
    proc = subprocess.Popen([sys.executable, "-m", "renderer.cli", "render", str(SCENE), "-o", str(pattern),
                             "--frames", "1:24", *SMALL], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while len(frames_in(out)) < 3:
        assert proc.poll() is None and time.monotonic() < deadline, "the render ended before it could be killed"
        time.sleep(0.005)
    proc.kill()
    proc.wait()
    kept = {name: (out / name).stat().st_mtime_ns for name in frames_in(out)}
    assert 3 <= len(kept) < 24

    code, err = luces(capsys, "render", SCENE, "-o", pattern, "--frames", "1:24", *SMALL, "--resume")
    assert code == 0, err
    assert f"rendered {24 - len(kept)} frames, {len(kept)} skipped as already rendered (--resume)" in err, err
    assert "took over the lock" in err  # the killed render's
    assert frames_in(out) == [f"f.{i:04d}.exr" for i in range(1, 25)]
    assert {name: (out / name).stat().st_mtime_ns for name in kept} == kept  # finished frames untouched
    assert sorted(p.name for p in out.iterdir()) == frames_in(out)  # no temporary files, no lock

    # The resumed sequence is the sequence an uninterrupted render makes.
    code, err = luces(capsys, "render", SCENE, "-o", tmp_path / "whole" / "f.####.exr", "--frames", "1:24", *SMALL)
    assert code == 0, err
    for name in frames_in(out):
        assert np.array_equal(read_exr(out / name)[0], read_exr(tmp_path / "whole" / name)[0]), name

    code, err = luces(capsys, "render", SCENE, "-o", pattern, "--frames", "1:24", *SMALL, "--resume")
    assert code == 0 and "rendered 0 frames, 24 skipped" in err and "no GL context needed" in err, err


def test_resume_renders_again_and_names_frames_of_another_job(tmp_path, capsys):
    scene = write_stage(tmp_path, ground(), material(), camera(),
                        light("SphereLight", "/L", np.eye(4), intensity=10.0), start=1.0, end=4.0)
    pattern = tmp_path / "out" / "f.####.exr"
    assert luces(capsys, "render", scene, "-o", pattern, *SMALL)[0] == 0
    assert luces(capsys, "render", scene, "-o", pattern, "--frames", "2", "--shadow-filter", "hard", "--overwrite",
                 *SMALL)[0] == 0
    code, err = luces(capsys, "render", scene, "-o", pattern, *SMALL, "--resume")
    assert code == 0, err
    assert "rendered 1 frames, 3 skipped" in err, err
    assert "--resume: rendering frame 2 again: f.0002.exr: shadow_filter 'hard', this job None" in err, err
    _, spec = read_exr(tmp_path / "out" / "f.0002.exr")
    assert '"shadow_filter": null' in spec.getattribute("luces:settings")


def test_resume_redoes_frames_after_the_job_changed_a_light(tmp_path, capsys):
    """luces:sceneHash covers the job files too: a job's light edit is another job's frames."""
    import json
    scene = write_stage(tmp_path, ground(), material(), camera(),
                        light("SphereLight", "/L", np.eye(4), intensity=10.0), start=1.0, end=2.0)
    job = tmp_path / "job.json"
    job.write_text(json.dumps({"version": 1, "scene": scene.name, "lights": {"/L": {"intensity": 20.0}}}))
    pattern = tmp_path / "out" / "f.####.exr"
    assert luces(capsys, "render", job, "-o", pattern, *SMALL)[0] == 0
    code, err = luces(capsys, "render", job, "-o", pattern, *SMALL, "--resume")
    assert code == 0 and "rendered 0 frames, 2 skipped" in err, err
    job.write_text(json.dumps({"version": 1, "scene": scene.name, "lights": {"/L": {"intensity": 40.0}}}))
    code, err = luces(capsys, "render", job, "-o", pattern, *SMALL, "--resume")
    assert code == 0 and "rendered 2 frames" in err and "skipped" not in err, err
    assert "--resume: rendering frame 1 again: f.0001.exr: luces:sceneHash" in err, err
