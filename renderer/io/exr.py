"""OpenEXR output through OpenImageIO: atomic files, written on a background thread.

Each frame goes to a hidden temporary name in the target folder and is renamed when complete,
so a crash or Ctrl-C never leaves a half-written frame under the real name.
"""
from __future__ import annotations

import os
import queue
import threading
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio

from ..errors import RenderError


def check_writable(folder: Path) -> None:
    """Fail before rendering, not after the first frame, when ``folder`` cannot take files."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".luces-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise RenderError(f"cannot write to output folder: {exc.strerror or exc}", file=str(folder),
                          hint="choose another -o folder or fix its permissions") from exc


def write_exr(path: Path, pixels: np.ndarray, channels: list[str], metadata: dict[str, Any],
              half: bool = True) -> None:
    """Write one EXR atomically (temporary name in the same folder, then rename).

    ``pixels`` may be float16 (written as is into a half file: no conversion on this thread) or
    anything numpy can turn into float32.
    """
    height, width, n = pixels.shape
    spec = oiio.ImageSpec(width, height, n, oiio.HALF if half else oiio.FLOAT)
    spec.channelnames = tuple(channels)
    alpha = channels.index("A") if "A" in channels else -1
    spec.alpha_channel = alpha
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # no wall-clock stamp: the same frame gives the same bytes
    for key, value in metadata.items():
        if isinstance(value, np.ndarray) and value.shape == (4, 4):
            spec.attribute(key, oiio.TypeDesc("matrix"), tuple(float(x) for x in value.T.reshape(-1)))
        elif isinstance(value, (int, np.integer)):
            spec.attribute(key, int(value))
        elif isinstance(value, (float, np.floating)):
            spec.attribute(key, float(value))
        else:
            spec.attribute(key, str(value))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.exr")
    out = oiio.ImageOutput.create(str(tmp))
    if out is None or not out.open(str(tmp), spec):
        raise RenderError(f"cannot open EXR for writing: {oiio.geterror()}", file=str(path),
                          hint="check the output folder")
    try:
        data = pixels if pixels.dtype == np.float16 else pixels.astype(np.float32, copy=False)
        ok = out.write_image(np.ascontiguousarray(data))
        err = out.geterror()
    finally:
        out.close()
    if not ok:
        tmp.unlink(missing_ok=True)
        raise RenderError(f"writing EXR failed: {err}", file=str(path), hint="is the disk full?")
    os.replace(tmp, path)


def read_exr(path: str | Path) -> tuple[np.ndarray, oiio.ImageSpec]:
    """Pixels (H, W, C float32) and the spec (channel names, metadata) of an image file."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise RenderError(f"cannot read image: {oiio.geterror()}", file=str(path), hint="is it an image file?")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
    finally:
        inp.close()
    if pixels is None:
        raise RenderError("cannot read image pixels", file=str(path), hint="the file may be truncated")
    return np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels), spec


class BackgroundWriter:
    """Writes frames on one worker thread through a bounded queue, so encoding overlaps rendering.

    The first write error is re-raised in the rendering thread on the next ``submit`` or at
    ``close``.
    """

    def __init__(self, max_pending: int = 3) -> None:
        self._queue: queue.Queue = queue.Queue(maxsize=max_pending)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="luces-exr-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._queue.get()
            if job is None:
                return
            if self._error is None:
                try:
                    write_exr(*job)
                except BaseException as exc:  # handed to the render thread
                    self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def submit(self, path: Path, pixels: np.ndarray, channels: list[str], metadata: dict[str, Any],
               half: bool = True) -> None:
        self._raise()
        self._queue.put((path, pixels, channels, metadata, half))

    def close(self) -> None:
        """Wait for every queued frame; re-raise the first error."""
        self._queue.put(None)
        self._thread.join()
        self._raise()
