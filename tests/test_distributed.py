"""Distributed rendering on real Dask clusters (renderer/distributed/): local worker processes, a
``dask scheduler`` with ``dask worker`` processes (one SIGKILLed mid-run), frames that fail alone,
a batch with a broken job, a worker that cannot read the scene, and no Dask in a plain render.
Every render is 64x64 and each worker draws with one llvmpipe thread."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import camera, ground, light, material, translate, write_stage
from renderer.cli import main
from renderer.errors import RenderError, UsageError
from renderer.frames import pattern_regex
from renderer.io.exr import read_exr

distributed = pytest.importorskip("distributed")  # in the test extra: CI runs these

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--width", "64", "--height", "64", "--quiet"]
SCENE = REPO / "scenes" / "courtyard_small.json"
ONE_THREAD = {**os.environ, "LP_NUM_THREADS": "1"}


def luces(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


def frames_in(folder: Path, pattern: str = "f.####.exr") -> list[str]:
    regex = pattern_regex(pattern)
    return sorted(p.name for p in folder.iterdir() if regex.match(p.name)) if folder.is_dir() else []


def assert_same_frames(a: Path, b: Path, count: int) -> None:
    """Both folders hold exactly ``count`` frames, pixel for pixel equal, and nothing else."""
    assert frames_in(a) == frames_in(b) and len(frames_in(a)) == count
    left = sorted(p.name for p in a.iterdir())
    assert left == frames_in(a), f"temporary files or a lock were left: {left}"
    for name in frames_in(a):
        assert np.array_equal(read_exr(a / name)[0], read_exr(b / name)[0]), name


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> Path:
    """The 12-frame courtyard rendered in-process: the reference every distributed render must equal."""
    folder = tmp_path_factory.mktemp("serial")
    assert main(["render", str(SCENE), "-o", str(folder / "f.####.exr"), "--frames", "1:12", *SMALL]) == 0
    return folder


@pytest.fixture(scope="module")
def cluster():
    """Two local worker processes, one thread each: a scheduler address for --scheduler and a Client."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  env={"LP_NUM_THREADS": "1"}) as local, distributed.Client(local) as client:
        yield client


def test_workers_2_is_bit_identical_to_the_in_process_render(tmp_path, capsys, serial, monkeypatch):
    monkeypatch.setenv("LP_NUM_THREADS", "1")
    out = tmp_path / "out"
    code, err = luces(capsys, "render", SCENE, "-o", out / "f.####.exr", "--frames", "1:12", *SMALL, "--workers", "2")
    assert code == 0, err
    assert "rendered 12 frames" in err and "programs compiled 4" in err, err  # one Renderer per worker
    assert_same_frames(out, serial, 12)


def test_plain_render_imports_no_dask(tmp_path):
    code = ("import sys; from renderer.cli import main; "
            f"assert main(['render', {str(SCENE)!r}, '-o', {str(tmp_path / 'f.####.exr')!r}, '--frames', '1', "
            "'--width', '32', '--height', '32', '--quiet']) == 0; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', 'dask_jobqueue')))")
    run = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]", run.stdout


def test_scheduler_with_a_worker_killed_mid_run(tmp_path, serial):
    """A real ``dask scheduler`` and two ``dask worker`` processes; one is SIGKILLed once frames
    appear. Dask gives its chunk to the other; every frame is there, equal to the serial render."""
    dask = Path(sys.executable).with_name("dask")
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(info)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not info.is_file():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.05)
        address = json.loads(info.read_text())["address"]
        workers = [subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                     "--name", f"w{i}"], cwd=tmp_path, env=ONE_THREAD, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL) for i in range(2)]
        procs += workers
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        render = subprocess.Popen([sys.executable, "-m", "renderer.cli", "render", str(SCENE), "-o",
                                   str(out / "f.####.exr"), "--frames", "1:12", *SMALL, "--scheduler", address,
                                   "--chunk", "3"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(render)
        while len(frames_in(out)) < 2:
            assert render.poll() is None and time.monotonic() < deadline + 60, render.communicate()
            time.sleep(0.005)
        workers[0].send_signal(signal.SIGKILL)
        assert workers[0].wait() == -signal.SIGKILL  # reaped, as a nanny would: its temporary files are dead
        _, err = render.communicate(timeout=180)
        assert render.returncode == 0, err
        assert workers[1].poll() is None
        assert "rendered 12 frames" in err, err
        assert_same_frames(out, serial, 12)
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)


def test_ctrl_c_stops_a_workers_render_leaving_only_whole_frames(tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C: the client cancels the tasks, the
    workers finish the frames in flight, and the run ends with one line, exit code 130."""
    out = tmp_path / "out"
    render = subprocess.Popen([sys.executable, "-m", "renderer.cli", "render", str(SCENE), "-o",
                               str(out / "f.####.exr"), "--frames", "1:24", *SMALL, "--workers", "2"], cwd=REPO,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                              preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while len(frames_in(out)) < 2:
        assert render.poll() is None and time.monotonic() < deadline, render.communicate()
        time.sleep(0.005)
    os.killpg(render.pid, signal.SIGINT)
    _, err = render.communicate(timeout=120)
    assert render.returncode == 130 and err.strip().splitlines()[-1] == "luces render: interrupted (SIGINT)", err
    assert "Traceback" not in err, err
    left = sorted(p.name for p in out.iterdir())
    assert left == frames_in(out) and 2 <= len(left) < 24, left
    for name in left:
        assert np.isfinite(read_exr(out / name)[0]).all()


def _flare_stage(folder: Path) -> Path:
    """A stage whose light is fine until frame 11 and beyond float32 at frame 12 (exposure 200)."""
    return write_stage(folder, ground(), material(), camera(),
                       light("SphereLight", "/Flare", translate((0.5, 2.0, 0.3)), intensity=10.0,
                             exposure={1.0: 0.0, 11.0: 0.0, 12.0: 200.0}),
                       start=1.0, end=10.0)


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")
def test_a_frame_that_fails_fails_alone(tmp_path, capsys, cluster):
    scene = _flare_stage(tmp_path)
    address = cluster.scheduler.address
    for where, extra in (("here", []), ("cluster", ["--scheduler", address])):
        out = tmp_path / where
        code, err = luces(capsys, "render", scene, "-o", out / "f.####.exr", "--frames", "1:12", *SMALL, *extra)
        assert code == 1, err
        assert frames_in(out) == [f"f.{i:04d}.exr" for i in range(1, 12)]  # every frame but 12
        table = err[err.index("1 failed frames"):]
        assert "12" in table and "/Flare" in table and "float32" in table, err
        assert "1 frames failed, 11 written" in err, err
    code, err = luces(capsys, "render", scene, "-o", tmp_path / "ff" / "f.####.exr", "--frames", "12,1,2", *SMALL,
                      "--fail-fast")
    assert code == 1 and frames_in(tmp_path / "ff") == [], err  # stopped at the first frame, 12


def test_batch_of_three_jobs_one_broken(tmp_path, capsys, cluster):
    jobs = []
    for name, frames in (("a", "1:3"), ("b", "4:5")):
        job = tmp_path / f"{name}.json"
        job.write_text(json.dumps({"version": 1, "scene": str(SCENE),
                                   "render": {"resolution": [64, 64], "frames": frames,
                                              "output": f"out_{name}/f.####.exr"}}))
        jobs.append(job)
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps({"version": 1, "scene": "missing.usda"}))
    jobs.insert(1, broken)
    report = tmp_path / "report.json"
    code, err = luces(capsys, "batch", *jobs, "--scheduler", cluster.scheduler.address, "--report", report, "--quiet")
    assert code == 1, err
    assert frames_in(tmp_path / "out_a") == ["f.0001.exr", "f.0002.exr", "f.0003.exr"], err
    assert frames_in(tmp_path / "out_b") == ["f.0004.exr", "f.0005.exr"], err
    assert "missing.usda" in err and "3 jobs" in err, err
    summary = json.loads(report.read_text())
    assert summary["exit_code"] == 1
    a, bad, b = summary["jobs"]
    assert (a["done"], b["done"], a["error"], b["error"]) == (3, 2, "", "")
    assert bad["done"] == 0 and "broken.json:1:25" in bad["error"] and "missing.usda" in bad["error"], bad


def test_a_worker_that_cannot_read_the_scene_is_named(tmp_path, cluster):
    import renderer

    scene_file = write_stage(tmp_path, ground(), material(), camera(),
                             light("SphereLight", "/L", translate((0.5, 2.0, 0.3)), intensity=10.0), start=1, end=2)
    scene = renderer.load(scene_file)
    scene_file.unlink()  # mounted where the client runs, not where the workers do
    with pytest.raises(RenderError) as info:
        renderer.render(scene, [1, 2], str(tmp_path / "out" / "f.####.exr"), width=32, height=32, client=cluster)
    message = str(info.value)
    assert "cannot read the scene" in message and str(scene_file) in message, message
    assert any(f"worker {w['name']} ({address}" in message
               for address, w in cluster.scheduler_info(n_workers=-1)["workers"].items()), message


def test_gpus_are_parsed_and_assigned_and_device_0_renders(tmp_path, capsys, monkeypatch):
    from renderer.distributed.devices import parse_gpus, worker_device
    from renderer.gl.context import egl_device

    assert parse_gpus("0,1, 3") == (0, 1, 3)
    for bad in ("", "0,,1", "a", "1,1", "-1"):
        with pytest.raises(UsageError):
            parse_gpus(bad)
    assert [worker_device(n, (2, 3)) for n in (0, 1, 2, "3")] == [2, 3, 2, 3]
    assert worker_device("tcp://10.0.0.1:4000", (0, 1)) is None and worker_device(0, ()) is None
    monkeypatch.setenv("LUCES_EGL_DEVICE", "1")
    assert egl_device(None) == 1 and egl_device(0) == 0
    monkeypatch.setenv("LUCES_EGL_DEVICE", "first")
    with pytest.raises(UsageError):
        egl_device(None)
    monkeypatch.delenv("LUCES_EGL_DEVICE")
    out = tmp_path / "out"
    code, err = luces(capsys, "render", SCENE, "-o", out / "f.####.exr", "--frames", "1", "--width", "32",
                      "--height", "32", "--quiet", "--gpus", "0")
    assert code == 0, err
    assert read_exr(out / "f.0001.exr")[1].getattribute("luces:eglDevice") == 0
    code, err = luces(capsys, "render", SCENE, "-o", out / "g.####.exr", "--frames", "1", *SMALL, "--gpus", "7")
    assert code == 1 and "no EGL device 7" in err, err


def test_jobqueue_config_is_read_and_its_mistakes_located(tmp_path):
    from renderer.distributed.cluster import read_jobqueue_config

    good = tmp_path / "slurm.yaml"
    good.write_text("jobqueue: slurm\njobs: 16\ncluster:\n  cores: 1\n  memory: 4GB\n")
    assert read_jobqueue_config(good) == ("SLURMCluster", 16, {"cores": 1, "memory": "4GB"})
    for text, what in (("jobqueue: kubernetes\n", "/jobqueue 'kubernetes'"), ("jobqueue: pbs\njobs: 0\n", "/jobs 0"),
                       ("jobqueue: sge\ncluster: [1]\n", "/cluster"), ("- 1\n", "not a mapping")):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(UsageError) as info:
            read_jobqueue_config(bad)
        assert what in str(info.value) and str(bad) in str(info.value), info.value
