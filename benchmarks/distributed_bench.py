"""Times distributed rendering and writes the "distributed" section of docs/BENCHMARKS.md
(run: python benchmarks/distributed_bench.py [--width 1280 --height 720]).

- The 48-frame demo as whole ``luces render`` commands: in-process, ``--workers 1``, ``--workers 2``
  (each a fresh process; the CLI's own frames/s excludes start-up, the wall time includes it).
- Worker start-up: a local cluster of one worker, then its first chunk (import, scene load, GL
  context, compile, upload) against a later chunk of the same size.
- Per-chunk dispatch overhead: chunks sent one at a time to one warm worker; the client's round
  trip minus the worker's own time for the chunk (submit, scheduling, pickling, the GL-thread hand-off).
- CPU per frame and bytes per frame, in-process, from which a model gives 8, 64 and 512 cores.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import write_section  # noqa: E402
from renderer.frame_loop import RenderSettings, render_sequence  # noqa: E402
from renderer.frames import output_paths  # noqa: E402

SCENE = ROOT / "scenes" / "courtyard.usda"
FRAMES = [float(f) for f in range(1, 49)]
CHUNK = 4  # frames per chunk in the dispatch measurement
FS_GBPS = 1.0  # assumed shared-filesystem write bandwidth, GB/s (one NFS server on 10 GbE)
RATE = re.compile(r"rendered (\d+) frames.*?, ([\d.]+) frames/s, into .*?/\s+\((.*)\)\s*$", re.M)


def command(width: int, height: int, out: Path, *extra: str) -> tuple[float, float, str]:
    """(wall s, the CLI's frames/s, GL renderer) of one ``luces render`` of the demo."""
    argv = [sys.executable, "-m", "renderer.cli", "render", str(SCENE), "-o", str(out / "f.####.exr"),
            "--width", str(width), "--height", str(height), "--quiet", *extra]
    t0 = time.perf_counter()
    run = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if run.returncode != 0:
        raise SystemExit(run.stderr)
    m = RATE.search(run.stderr)
    return wall, float(m.group(2)), m.group(3)


def in_process(width: int, height: int, out: Path) -> tuple[float, float]:
    """(CPU s per frame of this process's threads, mean EXR bytes per frame), start-up excluded."""
    scene = renderer.load(SCENE)
    cpu0 = time.process_time()
    result = render_sequence(scene, FRAMES, str(out / "f.####.exr"), RenderSettings(width, height),
                             show_progress=False)
    cpu = time.process_time() - cpu0
    sizes = [p.stat().st_size for p in result.files]
    return cpu / len(FRAMES), statistics.fmean(sizes)


def dispatch(width: int, height: int, out: Path) -> dict[str, float]:
    """Start-up and per-chunk overhead on a local cluster of one worker (ms)."""
    import distributed
    from renderer.distributed.pool import sequence_job
    from renderer.distributed.tasks import PLUGIN, RendererCache, render_chunk

    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        client.register_plugin(RendererCache(), name=PLUGIN)
        started = time.perf_counter() - t0
        scene = renderer.load(SCENE)
        out.mkdir(parents=True)
        pattern = str(out / "f.####.exr")
        job = sequence_job(scene, SCENE, FRAMES, output_paths(pattern, FRAMES), RenderSettings(width, height),
                           strict=False, fail_fast=False)
        rounds = []
        for first in range(0, len(FRAMES), CHUNK):
            t = time.perf_counter()
            part = client.submit(render_chunk, job, list(range(first, first + CHUNK)), pure=False).result()
            rounds.append((time.perf_counter() - t, part.wall_seconds, part.setup_seconds))
    overheads = [(trip - worker) * 1e3 for trip, worker, _ in rounds[1:]]
    return {"cluster": started * 1e3, "first_chunk": rounds[0][0] * 1e3, "first_setup": rounds[0][2] * 1e3,
            "later_chunk": statistics.median(trip for trip, _, _ in rounds[1:]) * 1e3,
            "overhead": statistics.median(overheads), "chunks": len(overheads)}


def model(cpu_s: float, bytes_per_frame: float, overhead_ms: float, chunk: int) -> list[str]:
    """Throughput on N cores: the least of compute (N / CPU s per frame), the scheduler (one chunk
    per dispatch overhead, serialised, an upper bound on its cost) and the filesystem."""
    rows = ["| cores | compute-bound frames/s | scheduler bound (chunks of 32) | filesystem bound | "
            "model frames/s | stops on |", "|---|---|---|---|---|---|"]
    scheduler = chunk / (overhead_ms / 1e3)
    filesystem = FS_GBPS * 1e9 / bytes_per_frame
    for cores in (8, 64, 512):
        compute = cores / cpu_s
        bounds = {"compute": compute, "scheduler": scheduler, "filesystem": filesystem}
        limit = min(bounds, key=bounds.get)
        rows.append(f"| {cores} | {compute:.0f} | {scheduler:.0f} | {filesystem:.0f} | {bounds[limit]:.0f} | "
                    f"{'scales (compute)' if limit == 'compute' else limit} |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    args = parser.parse_args()
    w, h = args.width, args.height
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = {"in-process": command(w, h, tmp / "a"),
                "--workers 1": command(w, h, tmp / "b", "--workers", "1"),
                "--workers 2": command(w, h, tmp / "c", "--workers", "2")}
        cpu_s, size = in_process(w, h, tmp / "d")
        d = dispatch(w, h, tmp / "e")
    gl = runs["in-process"][2]
    base = runs["in-process"][1]
    lines = ["## Distributed rendering (benchmarks/distributed_bench.py)", "",
             f"Made by `python benchmarks/distributed_bench.py --width {w} --height {h}` on "
             f"{datetime.date.today().isoformat()}; {platform.machine()}, {os.cpu_count()} cores, "
             f"GL renderer `{gl}`. One run each on a machine shared with other work (load average "
             f"{load:.1f} at the start): read the ratios, not the last digit.", "",
             f"The demo (`scenes/courtyard.usda`, {len(FRAMES)} frames, {w}x{h}, half EXRs). A local worker's "
             "llvmpipe gets cores / workers rasterizer threads; the in-process render uses them all.", "",
             "| run | frames/s (render, the CLI's own) | vs in-process | whole command s (start-up included) |",
             "|---|---|---|---|"]
    for name, (wall, rate, _) in runs.items():
        lines.append(f"| `luces render` {name} | {rate:.2f} | {rate / base:.2f} | {wall:.1f} |")
    lines += ["", "| start-up and dispatch (one local worker) | ms |", "|---|---|",
              f"| local cluster of one worker up (`LocalCluster` + `Client`) | {d['cluster']:.0f} |",
              f"| first chunk of {CHUNK} frames (import, scene load, GL context, compile, upload, render) "
              f"| {d['first_chunk']:.0f} |",
              f"| ... of which the worker's set-up before its first frame | {d['first_setup']:.0f} |",
              f"| a later chunk of {CHUNK} frames (round trip) | {d['later_chunk']:.0f} |",
              f"| per-chunk dispatch overhead (round trip minus the worker's time, median of {d['chunks']}) "
              f"| {d['overhead']:.1f} |",
              f"| per-frame overhead at the default chunk sizes (overhead / {CHUNK}; 32-frame chunks: / 32) | "
              f"{d['overhead'] / CHUNK:.2f} ({d['overhead'] / 32:.2f}) |", "",
              f"Per frame in-process: {cpu_s * 1e3:.0f} ms of CPU (rasterizer, readback and EXR encoder threads "
              f"together), {size / 1e6:.2f} MB of EXR.", "",
              f"Model (shared filesystem assumed to take {FS_GBPS:g} GB/s; EXR encoding runs on each worker, so it "
              "scales with the cores and is inside the CPU per frame):", ""]
    lines += model(cpu_s, size, d["overhead"], 32)
    stops = next((cores for cores, row in zip((8, 64, 512), lines[-3:]) if "scales" not in row), None)
    lines += ["", "The scheduler bound counts every chunk's whole dispatch round trip as serial scheduler time, an "
              "upper bound (Dask's scheduler spends well under a millisecond of CPU per task); larger `--chunk` "
              "raises it further. The filesystem bound moves only with a faster filesystem or fewer bytes per "
              "frame (half floats, no AOVs). "
              + (f"By this model the render stops scaling with the cores at {stops} cores, on the "
                 f"{lines[-3:][(8, 64, 512).index(stops)].rsplit('|', 2)[-2].strip()}."
                 if stops else "By this model it still scales with the cores at 512.")
              + f" The filesystem bound is met at about {FS_GBPS * 1e9 / size * cpu_s:.0f} cores, the scheduler's "
                f"at about {32 / (d['overhead'] / 1e3) * cpu_s:.0f}: where it stops scaling, it stops on the "
                "filesystem."]
    write_section(ROOT / "docs" / "BENCHMARKS.md", "distributed", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
