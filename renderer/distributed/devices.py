"""Which EGL device each worker renders on: ``--gpus 0,1,2,3``, one worker per GPU."""
from __future__ import annotations

from ..errors import UsageError

_HINT = "name EGL device indices separated by commas, e.g. --gpus 0,1"


def parse_gpus(text: str) -> tuple[int, ...]:
    """The device indices of ``--gpus``, in order, each once."""
    parts = [p.strip() for p in text.split(",")]
    if not parts or any(not p.isdigit() for p in parts):
        raise UsageError(f"--gpus {text!r} is not a list of device indices", hint=_HINT)
    devices = tuple(int(p) for p in parts)
    if len(set(devices)) != len(devices):
        raise UsageError(f"--gpus {text!r} names a device twice", hint="each GPU gets one worker: name it once")
    return devices


def worker_device(name: object, gpus: tuple[int, ...]) -> int | None:
    """The device of the worker called ``name`` (a local cluster numbers its workers 0, 1, ...):
    ``gpus`` in turn by that number; None where no GPUs were named or the worker has no number
    (a ``dask worker`` process: it takes $LUCES_EGL_DEVICE instead)."""
    if not gpus:
        return None
    text = str(name)
    if not text.isdigit():
        return None
    return gpus[int(text) % len(gpus)]
