"""The client's side of a distributed render: the frames cut into contiguous chunks, one Dask task
each, submitted as one pool (one job or a batch of them), gathered as they finish, cancelled on
Ctrl-C. A worker that dies mid-chunk is Dask's to handle: the scheduler gives the chunk to another
worker (up to ``distributed.scheduler.allowed-failures`` deaths, then KilledWorker); the frames the
dead worker had already renamed into place stay, and the chunk's rerun rewrites them identically.
"""
from __future__ import annotations

import math
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from distributed import as_completed, wait
from distributed.client import FutureCancelledError

from ..errors import LucesError, RenderError
from ..frame_loop import RenderResult, RenderSettings, planned_kind
from ..gl.frame_output import scene_hash
from ..io.sequence import check_existing
from ..progress import progress
from ..scene import Scene
from .tasks import PLUGIN, RendererCache, SequenceJob, render_chunk, stop_run

CHUNKS_PER_WORKER = 4  # enough tasks to even out the workers' speeds, few enough to reuse shadow maps
MAX_CHUNK = 32
STOP_WAIT_S = 120.0  # at Ctrl-C: how long to wait for the workers' frames in flight


def chunk_size(frames: int, workers: int, given: int | None = None) -> int:
    """Frames per task: ``given`` (--chunk), else about four chunks per worker, at most 32 frames."""
    if given is not None:
        return given
    return max(1, min(MAX_CHUNK, math.ceil(frames / (max(workers, 1) * CHUNKS_PER_WORKER))))


def chunks(todo: list[int], size: int) -> list[list[int]]:
    """``todo`` (frame indices in order) cut into runs of ``size``."""
    return [todo[i:i + size] for i in range(0, len(todo), size)]


@dataclass
class PoolEntry:
    """One job of a pool: what to render, where its results go, and how its progress shows."""

    job: SequenceJob
    todo: list[int]
    result: RenderResult
    advance: Callable[[str], None] = lambda note: None
    error: LucesError | None = None  # what ended the job (a worker could not read the scene, say)
    futures: list[Any] = field(default_factory=list)


def sequence_job(scene: Scene, scene_file: str | Path, frames: list[float], paths: list[Path],
                 settings: RenderSettings, *, strict: bool, fail_fast: bool) -> SequenceJob:
    """The job as workers get it: the scene by absolute path, the hash the client read."""
    return SequenceJob(scene_path=str(Path(scene_file).resolve()), scene_hash=scene_hash(scene),
                       camera=settings.camera, strict=strict, frames=tuple(frames),
                       paths=tuple(str(p.resolve()) for p in paths), settings=settings, run=uuid.uuid4().hex,
                       fail_fast=fail_fast)


def ensure_plugin(client: Any) -> None:
    """Register the worker plugin where a client (one the caller made) has workers without it."""
    found = client.run(lambda dask_worker: PLUGIN in dask_worker.plugins)
    if not found or not all(found.values()):
        client.register_plugin(RendererCache(), name=PLUGIN)


def run_pool(client: Any, entries: list[PoolEntry], chunk: int | None = None, fail_fast: bool = False) -> None:
    """Render every entry's frames on the client's workers; results go into each entry. A chunk that
    raises ends its job (``entry.error``) and the other jobs go on; ``fail_fast`` cancels everything
    at the first failed frame. Ctrl-C cancels the tasks and waits for the frames in flight."""
    ensure_plugin(client)
    start = time.perf_counter()
    workers = len(client.scheduler_info(n_workers=-1)["workers"])
    owner: dict[Any, tuple[PoolEntry, list[int]]] = {}
    for entry in entries:
        for piece in chunks(entry.todo, chunk_size(len(entry.todo), workers, chunk)):
            future = client.submit(render_chunk, entry.job, piece, pure=False,
                                   key=f"luces-chunk-{entry.job.run[:12]}-{piece[0]}")
            entry.futures.append(future)
            owner[future] = (entry, piece)
    try:
        for future in as_completed(list(owner)):
            entry, piece = owner[future]
            try:
                part = future.result()
            except FutureCancelledError:
                continue
            except Exception as exc:  # noqa: BLE001 - reported as the job's located error
                _fail_job(client, entry, piece, exc)
                continue
            entry.result.add(part)
            entry.result.wall_seconds = time.perf_counter() - start
            for t in [entry.job.frames[i] for i in piece][:len(part.files) + len(part.failed)]:
                entry.advance(f"frame {t:g}")
            if fail_fast and part.failed:
                client.cancel(list(owner))
                break
    except KeyboardInterrupt:
        client.cancel(list(owner))
        for run in {entry.job.run for entry in entries}:
            client.run(stop_run, run)
        wait(list(owner), timeout=STOP_WAIT_S)
        raise


def _fail_job(client: Any, entry: PoolEntry, piece: list[int], exc: Exception) -> None:
    """A chunk raised: its job ends with a located error, its other chunks are cancelled."""
    if entry.error is not None:
        return
    first, last = entry.job.frames[piece[0]], entry.job.frames[piece[-1]]
    if isinstance(exc, LucesError):
        entry.error = exc
    elif type(exc).__name__ == "KilledWorker":
        entry.error = RenderError(f"frames {first:g}..{last:g} were being rendered by every worker that died "
                                  f"({exc})", file=entry.job.scene_path,
                                  hint="look at the workers' logs (memory, GPU driver); raise "
                                       "distributed.scheduler.allowed-failures to retry more")
    else:
        entry.error = RenderError(f"a worker failed on frames {first:g}..{last:g}: {type(exc).__name__}: {exc}",
                                  file=entry.job.scene_path, hint="run with --debug, or see the worker's log")
    client.cancel(entry.futures)


def render_on_client(client: Any, scene: Scene, scene_file: str | Path, frames: list[float], output: str,
                     paths: list[Path], todo: list[int], settings: RenderSettings, result: RenderResult, *,
                     overwrite: bool, fail_fast: bool, chunk: int | None, strict: bool, show_progress: bool,
                     warn: Callable[[str], None]) -> None:
    """``render_sequence``'s frames at ``todo`` on ``client``'s workers (the sequence lock is held)."""
    replaced = {paths[frames.index(t)].name for t, _ in result.redone}
    check_existing(output, paths, planned_kind(scene, frames, settings), overwrite, warn, replaced=replaced)
    if not todo:
        return
    job = sequence_job(scene, scene_file, frames, paths, settings, strict=strict, fail_fast=fail_fast)
    with progress("render", len(todo), enabled=show_progress) as bar:
        entry = PoolEntry(job, todo, result, bar.advance)
        run_pool(client, [entry], chunk, fail_fast)
    if entry.error is not None:
        raise entry.error
