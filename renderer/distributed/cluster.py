"""The Dask client a render runs on: a local cluster (``--workers N``), a running scheduler
(``--scheduler tcp://host:8786``) or a dask-jobqueue cluster from a small config file
(``--scheduler slurm.yaml``). Every worker gets the RendererCache plugin (renderer/distributed/tasks.py)."""
from __future__ import annotations

import logging
import os
import signal
import threading
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any, Iterator

from ..errors import RenderError, UsageError

JOBQUEUE_KINDS = {"slurm": "SLURMCluster", "pbs": "PBSCluster", "sge": "SGECluster", "lsf": "LSFCluster",
                  "htcondor": "HTCondorCluster", "oar": "OARCluster", "moab": "MoabCluster"}
CONNECT_TIMEOUT_S = 30


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise UsageError(f"--workers, --scheduler and client= need Dask distributed ({exc})",
                         hint="pip install 'luces[distributed]'") from None
    return distributed


def worker_env(workers: int) -> dict[str, str]:
    """Environment of local workers: llvmpipe gets each worker its share of the cores (unless
    LP_NUM_THREADS is set), so N workers do not each start a thread per core."""
    if "LP_NUM_THREADS" in os.environ:
        return {}
    return {"LP_NUM_THREADS": str(max(1, (os.cpu_count() or 1) // workers))}


def read_jobqueue_config(path: Path) -> tuple[str, int, dict[str, Any]]:
    """(cluster class name, jobs, keyword arguments) of a dask-jobqueue config file:
    ``{jobqueue: slurm, jobs: 8, cluster: {cores: 1, memory: 4GB, ...}}`` in YAML or JSON."""
    import yaml

    def bad(what: str) -> UsageError:
        return UsageError(f"dask-jobqueue config: {what}", file=str(path),
                          hint=f"write 'jobqueue: <{'|'.join(JOBQUEUE_KINDS)}>', 'jobs: N' and a 'cluster:' mapping "
                               "of the cluster class's arguments (docs/distributed.md)")
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise bad(f"cannot read it: {exc}") from None
    if not isinstance(doc, dict):
        raise bad("it is not a mapping")
    kind = doc.get("jobqueue")
    if kind not in JOBQUEUE_KINDS:
        raise bad(f"/jobqueue {kind!r} is not one of {', '.join(JOBQUEUE_KINDS)}")
    jobs = doc.get("jobs", 1)
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise bad(f"/jobs {jobs!r} is not a positive integer")
    kwargs = doc.get("cluster", {})
    if not isinstance(kwargs, dict):
        raise bad("/cluster is not a mapping")
    return JOBQUEUE_KINDS[kind], jobs, kwargs


@contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None,
                gpus: tuple[int, ...] = ()) -> Iterator[Any]:
    """A Dask client with the renderer plugin on every worker; closed (and a cluster made here
    shut down) on the way out."""
    distributed = _import_distributed()
    from .tasks import PLUGIN, RendererCache

    logging.getLogger("distributed").setLevel(logging.WARNING)  # its start-up and shut-down notes

    with ExitStack() as stack:
        if workers is not None:
            with _children_ignore_sigint():
                cluster = stack.enter_context(distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                    dashboard_address=":8787" if _has_bokeh() else None, env=worker_env(workers)))
            client = stack.enter_context(distributed.Client(cluster))
        elif scheduler is not None and Path(scheduler).suffix.lower() in (".yaml", ".yml", ".json"):
            name, jobs, kwargs = read_jobqueue_config(Path(scheduler))
            import dask_jobqueue

            cluster = stack.enter_context(getattr(dask_jobqueue, name)(**kwargs))
            cluster.scale(jobs=jobs)
            client = stack.enter_context(distributed.Client(cluster))
        elif scheduler is not None:
            try:
                client = stack.enter_context(distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S))
            except (OSError, TimeoutError, ValueError) as exc:
                raise RenderError(f"cannot reach the Dask scheduler at {scheduler}: {exc}",
                                  hint="start one with 'dask scheduler' and pass its address (tcp://host:8786)") \
                    from None
        else:
            raise UsageError("open_client needs workers or a scheduler", hint="pass --workers N or --scheduler ADDRESS")
        client.register_plugin(RendererCache(gpus), name=PLUGIN)
        yield client


@contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Start local workers with SIGINT ignored (a disposition they inherit): Ctrl-C in a terminal
    reaches the whole process group, and it is the client that stops the run (cancels the tasks,
    lets the frames in flight finish, then shuts the workers down). A Ctrl-C in these seconds of
    start-up is lost."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _has_bokeh() -> bool:
    """The dashboard needs bokeh; without it the local cluster starts none (and warns of nothing)."""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None
