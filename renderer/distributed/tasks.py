"""What runs on a Dask worker: one Renderer per job, kept across the job's chunks, on one GL thread.

A worker plugin (``RendererCache``) holds the worker's GL context and its last few Renderers,
keyed by the job (scene path and hash, settings, frames), so a worker compiles, uploads and draws
static shadow maps once per job, not per chunk. They live only on the worker and are never
pickled: a task carries a ``SequenceJob`` (paths and settings) and a list of frame indices, and
returns a RenderResult. All GL work runs on the plugin's one thread, since an EGL context is
current on one thread only. Each worker reads the scene by its path and writes frames under
temporary names renamed into place (renderer/io/exr.py), on a filesystem every worker shares.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import socket
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin, get_worker

from ..errors import LucesError, RenderError
from ..frame_loop import Renderer, RenderResult, RenderSettings, device_metadata, render_frames_into
from ..gl.context import create_context, egl_device
from ..gl.counters import Counters
from ..gl.frame_output import scene_hash
from ..io.exr import BackgroundWriter
from ..io.sequence import remove_dead_temps
from .devices import worker_device

PLUGIN = "luces-renderers"
KEEP = 2  # Renderers a worker keeps: a batch interleaves jobs only where one ends and the next starts
_SHARED_FS = "mount the shared filesystem at the same path on every worker (docs/distributed.md)"


@dataclass(frozen=True)
class SequenceJob:
    """One sequence as a worker needs it: the scene file to read by path, the settings, every frame
    of the job (the plan's range) and its output path. Small and picklable: no Scene, no GL."""

    scene_path: str  # absolute; a scene file or a render job
    scene_hash: str  # of the scene file as the client read it (luces:sceneHash)
    camera: str | None
    strict: bool
    frames: tuple[float, ...]
    paths: tuple[str, ...]
    settings: RenderSettings
    run: str  # one render's id: Ctrl-C stops that run's chunks
    fail_fast: bool = False

    @property
    def key(self) -> str:
        """What a cached Renderer must match: the scene, its hash, the settings and the frames."""
        text = json.dumps([self.scene_path, self.scene_hash, self.camera, self.strict, asdict(self.settings),
                           list(self.frames)], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


class ChunkStopped(Exception):
    """The client stopped this run (Ctrl-C): the chunk ends after the frame being rendered."""


class RendererCache(WorkerPlugin):
    """The worker's GL thread, context and Renderers (set up on the worker, never sent back)."""

    name = PLUGIN

    def __init__(self, gpus: tuple[int, ...] = ()) -> None:
        self.gpus = tuple(gpus)

    def setup(self, worker: Any) -> None:
        self.worker = worker
        self.device = egl_device(worker_device(worker.name, self.gpus))
        self.gl = ThreadPoolExecutor(max_workers=1, thread_name_prefix="luces-gl")
        self.ctx = None
        self.renderers: OrderedDict[str, Renderer] = OrderedDict()
        self.reported: dict[str, dict[str, int]] = {}  # per Renderer: its counters as last sent to the client
        self.stopped: set[str] = set()
        self.lock = threading.Lock()

    def teardown(self, worker: Any) -> None:
        self.gl.submit(self._release).result()
        self.gl.shutdown()

    def _release(self) -> None:
        for renderer in self.renderers.values():
            renderer.release()
        self.renderers.clear()
        if self.ctx is not None:
            self.ctx.release()
            self.ctx = None

    def who(self) -> str:
        """This worker in words, for errors: its name, address and host."""
        return f"worker {self.worker.name} ({self.worker.address} on host {socket.gethostname()})"

    def stop(self, run: str) -> None:
        with self.lock:
            self.stopped.add(run)

    def renderer(self, job: SequenceJob) -> Renderer:
        """The job's Renderer: the cached one, else one made now (GL thread only)."""
        key = job.key
        if key in self.renderers:
            self.renderers.move_to_end(key)
            return self.renderers[key]
        scene = self._load(job)
        if self.ctx is None:
            self.ctx = create_context(self.device)
        self.renderers[key] = Renderer(scene, job.settings, self.ctx, list(job.frames))
        self.reported[key] = asdict(Counters())  # its set-up (compiles, uploads) goes with its first chunk
        while len(self.renderers) > KEEP:
            old, renderer = self.renderers.popitem(last=False)
            renderer.release()
            del self.reported[old]
        return self.renderers[key]

    def _load(self, job: SequenceJob) -> Any:
        """The job's scene read from its path here, checked to be the file the client read."""
        import renderer

        path = Path(job.scene_path)
        if not path.is_file() or not os.access(path, os.R_OK):
            reason = "it is not there" if not path.exists() else "it is not a readable file"
            raise RenderError(f"{self.who()} cannot read the scene: {reason}", file=str(path), hint=_SHARED_FS)
        try:
            scene = renderer.load(path, camera=job.camera, strict=job.strict)
        except LucesError as exc:
            raise RenderError(f"{self.who()} cannot load the scene: {exc}", file=str(path), hint=_SHARED_FS) from None
        found = scene_hash(scene)
        if found != job.scene_hash:
            raise RenderError(f"{self.who()} reads another version of the scene {scene.source} (hash {found!r}, "
                              f"the client's {job.scene_hash!r})", file=str(path),
                              hint="every worker must see the same files: " + _SHARED_FS)
        return scene

    def render(self, job: SequenceJob, indices: list[int]) -> RenderResult:
        """Render the job's frames at ``indices`` into their files (GL thread only)."""
        start = time.perf_counter()
        renderer = self.renderer(job)
        # A worker killed mid-write on this host left a temporary file; only this host can tell it is dead.
        remove_dead_temps(Path(job.paths[indices[0]]).parent, logging.getLogger("luces").info)
        result = RenderResult(gl_renderer=renderer.gl_renderer, setup_seconds=time.perf_counter() - start)
        writer = BackgroundWriter()
        items = [(job.frames[i], Path(job.paths[i])) for i in indices]
        try:
            render_frames_into(renderer, items, writer, result, fail_fast=job.fail_fast,
                               advance=lambda note: self._check_stopped(job.run),
                               extra=device_metadata(self.device))
            writer.close()
        except BaseException:
            writer.stop(keep_queued=True)  # the frames rendered are whole: write them
            raise
        before, after = self.reported[job.key], asdict(renderer.counters)
        result.counters = Counters(**{k: after[k] - before[k] for k in after})
        self.reported[job.key] = after
        result.wall_seconds = time.perf_counter() - start
        return result

    def _check_stopped(self, run: str) -> None:
        with self.lock:
            if run in self.stopped:
                raise ChunkStopped(run)


def render_chunk(job: SequenceJob, indices: list[int]) -> RenderResult:
    """The Dask task: the job's frames at ``indices``, rendered by this worker's cached Renderer."""
    plugin = get_worker().plugins[PLUGIN]
    return plugin.gl.submit(plugin.render, job, indices).result()


def stop_run(run: str, dask_worker: Any) -> None:
    """Run on every worker at Ctrl-C (``client.run``): its chunks of ``run`` end after their frame."""
    plugin = dask_worker.plugins.get(PLUGIN)
    if plugin is not None:
        plugin.stop(run)
