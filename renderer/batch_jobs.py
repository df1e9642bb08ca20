"""Many render jobs (schemas/job.schema.json) as one pool of work: ``luces batch`` and ``renderer.batch``.

Every job is loaded and resolved here first (frames, settings, output: as ``luces render JOB``
would), so a broken job is reported with its located error and the others still render. Without a
client the jobs render one after another in this process; with one, the chunks of every job go to
the workers as one pool (renderer/distributed/pool.py), each job holding its sequence's lock.
"""
from __future__ import annotations

import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from .errors import LucesError
from .frame_loop import FramesFailed, RenderResult, render_sequence, resume_frames, sequence_output
from .progress import console, progress


@dataclass
class JobOutcome:
    """What became of one job: its result (frames written, failed, skipped), or the error that stopped it."""

    job: str
    output: str = ""
    frames: int = 0
    result: RenderResult = field(default_factory=RenderResult)
    error: str = ""  # the located error that ended the job before or while it rendered
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.error and not self.result.failed

    def as_dict(self) -> dict[str, Any]:
        """The job as ``--report`` writes it."""
        r = self.result
        return {"job": self.job, "output": self.output, "frames": self.frames, "done": len(r.files),
                "failed": [{"frame": f.frame, "where": f.where, "error": f.error} for f in r.failed],
                "skipped": len(r.resumed), "redone": [{"frame": t, "why": why} for t, why in r.redone],
                "seconds": round(self.seconds, 3), "error": self.error}


@dataclass
class _Job:
    outcome: JobOutcome
    scene: Any
    frames: list[float]
    settings: Any


def _prepare(path: str | Path) -> _Job:
    """Load and resolve one job file as ``luces render JOB`` does; LucesError when it is broken."""
    import renderer
    from .commands.job import job_frames, job_settings
    from .errors import UsageError
    from .io.json_scene import is_job

    path = Path(path)
    if path.suffix.lower() != ".json" or not is_job(path):
        raise UsageError("not a render job (a JSON file with \"version\" and \"scene\")", file=str(path),
                         hint="luces batch takes render jobs (schemas/job.schema.json); render a scene with luces render")
    scene, from_file = renderer.load_with_settings(path)
    frames = job_frames(scene, None, from_file)
    settings = job_settings(scene, from_file)
    output = from_file.get("output") or f"out/{path.stem}.####.exr"
    return _Job(JobOutcome(str(path), output, len(frames)), scene, frames, settings)


def batch(jobs: list[str | Path], client: Any = None, *, resume: bool = False, fail_fast: bool = False,
          overwrite: bool = False, chunk: int | None = None, show_progress: bool = False,
          warn: Callable[[str], None] | None = None) -> list[JobOutcome]:
    """Render every job file; one outcome per job, in order. Never raises for a job's own error:
    it is in that job's outcome (interrupts and usage errors of the call itself do raise)."""
    import logging

    warn = warn or logging.getLogger("luces").warning
    outcomes: list[JobOutcome] = []
    ready: list[_Job] = []
    for path in jobs:
        try:
            job = _prepare(path)
        except LucesError as exc:
            outcomes.append(JobOutcome(str(path), error=str(exc)))
            continue
        outcomes.append(job.outcome)
        ready.append(job)
    if client is None:
        for job in ready:
            _render_here(job, resume, fail_fast, overwrite, show_progress, warn)
    else:
        _render_pool(client, ready, resume, fail_fast, overwrite, chunk, show_progress, warn)
    return outcomes


def _render_here(job: _Job, resume: bool, fail_fast: bool, overwrite: bool, show_progress: bool,
                 warn: Callable[[str], None]) -> None:
    start = time.perf_counter()
    outcome = job.outcome
    try:
        outcome.result = render_sequence(job.scene, job.frames, outcome.output, job.settings,
                                         show_progress=show_progress, overwrite=overwrite, warn=warn, resume=resume,
                                         fail_fast=fail_fast, scene_file=outcome.job)
    except FramesFailed as failed:
        outcome.result = failed.result
    except LucesError as exc:
        outcome.error = str(exc)
    outcome.seconds = time.perf_counter() - start


def _render_pool(client: Any, jobs: list[_Job], resume: bool, fail_fast: bool, overwrite: bool, chunk: int | None,
                 show_progress: bool, warn: Callable[[str], None]) -> None:
    """Every job's frames on the client's workers at once; each job's lock held throughout."""
    from .distributed.pool import PoolEntry, run_pool, sequence_job
    from .frame_loop import planned_kind
    from .io.sequence import check_existing

    start = time.perf_counter()
    entries: list[tuple[_Job, PoolEntry]] = []
    with ExitStack() as stack:
        for job in jobs:
            outcome = job.outcome
            try:
                paths = stack.enter_context(sequence_output(outcome.output, job.frames, warn))
                todo = resume_frames(job.scene, job.settings, job.frames, paths, outcome.result) if resume \
                    else list(range(len(job.frames)))
                for t, why in outcome.result.redone:
                    warn(f"{outcome.job}: --resume: rendering frame {t:g} again: {why}")
                replaced = {paths[job.frames.index(t)].name for t, _ in outcome.result.redone}
                check_existing(outcome.output, paths, planned_kind(job.scene, job.frames, job.settings), overwrite,
                               warn, replaced=replaced)
                pool_job = sequence_job(job.scene, outcome.job, job.frames, paths, job.settings, strict=False,
                                        fail_fast=fail_fast)
            except LucesError as exc:
                outcome.error = str(exc)
                continue
            entries.append((job, PoolEntry(pool_job, todo, outcome.result)))
        with job_bars([(Path(j.outcome.job).stem, len(e.todo)) for j, e in entries], show_progress) as bars:
            for (_, entry), advance in zip(entries, bars):
                entry.advance = advance
            run_pool(client, [e for _, e in entries], chunk, fail_fast)
    for job, entry in entries:
        if entry.error is not None:
            job.outcome.error = str(entry.error)
        job.outcome.seconds = entry.result.wall_seconds or time.perf_counter() - start


@contextmanager
def job_bars(jobs: list[tuple[str, int]], enabled: bool) -> Iterator[list[Callable[[str], None]]]:
    """One progress reporter per (label, total): bars in one display on a terminal, else lines."""
    if enabled and console.is_terminal:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("[cyan]{task.fields[note]}"), TimeElapsedColumn(), console=console) as bar:
            tasks = [bar.add_task(label, total=total, note="") for label, total in jobs]
            yield [lambda note, task=task: bar.update(task, advance=1, note=note) for task in tasks]
        return
    with ExitStack() as stack:
        yield [stack.enter_context(progress(label, total, enabled)).advance for label, total in jobs]
