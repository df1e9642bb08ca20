"""OpenEXR output through OpenImageIO: atomic files, written on a background thread.

Each frame goes to a hidden temporary name in the target folder and is renamed when complete,
so a crash or Ctrl-C never leaves a half-written frame under the real name.
"""
from __future__ import annotations

import errno
import os
import queue
import re
import socket
import threading
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio

from ..errors import LucesError, RenderError


_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)@(?P<host>[A-Za-z0-9-]*)\.tmp\.exr$")
_EXR_MAGIC = b"\x76\x2f\x31\x01"


def this_host() -> str:
    """The host name as temporary files and lock files record it."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname().split(".")[0])


def temp_path(path: Path) -> Path:
    """Hidden name a frame is written under before the rename: ``.<name>.<pid>@<host>.tmp.exr``."""
    return path.with_name(f".{path.name}.{os.getpid()}@{this_host()}.tmp.exr")


def temp_owner(name: str) -> tuple[str, int] | None:
    """(host, pid) of the process that wrote the temporary file ``name``; None for other names."""
    m = _TEMP.match(name)
    return (m.group("host"), int(m.group("pid"))) if m else None


def check_writable(folder: Path, error: type[LucesError] = RenderError,
                   hint: str = "choose another -o folder or fix its permissions") -> None:
    """Fail before the work, not after it, when ``folder`` cannot take files (made if missing)."""
    if folder.exists() and not folder.is_dir():
        raise error("cannot write to output folder: it is an existing file (ENOTDIR)", file=str(folder),
                    hint=hint)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".luces-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise error(f"cannot write to output folder: {os_reason(exc)}", file=str(folder), hint=hint) from exc


def check_frame_path(path: Path) -> None:
    """Refuse a frame name that is taken by a folder (the rename would fail after the render)."""
    if path.is_dir():
        raise RenderError("the output frame's name is an existing folder", file=str(path),
                          hint="choose another -o pattern or move the folder away")


def os_reason(exc: OSError) -> str:
    """An OSError as text that is never empty: its message and errno name."""
    name = errno.errorcode.get(exc.errno or 0)
    text = exc.strerror or str(exc) or "unknown operating-system error"
    return f"{text} ({name})" if name else text


def folder_reason(folder: Path) -> str:
    """Why a folder would not take a file, as far as the OS tells (for writers that give no reason)."""
    if not folder.exists():
        return "the folder does not exist (ENOENT)"
    if not folder.is_dir():
        return f"{folder} is not a folder (ENOTDIR)"
    if not os.access(folder, os.W_OK):
        return "permission denied (EACCES)"
    try:
        if os.statvfs(folder).f_bavail == 0:
            return "no space left on device (ENOSPC)"
    except OSError as exc:
        return os_reason(exc)
    return "the file came out empty or truncated (disk full or quota exceeded?)"


def _image_spec(width: int, height: int, channels: list[str], metadata: dict[str, Any], half: bool) -> oiio.ImageSpec:
    spec = oiio.ImageSpec(width, height, len(channels), oiio.HALF if half else oiio.FLOAT)
    spec.channelnames = tuple(channels)
    spec.alpha_channel = channels.index("A") if "A" in channels else -1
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
    return spec


def _is_complete(path: Path, height: int) -> bool:
    """Whether ``path`` is a whole EXR: its magic number, and its last scanline decodes (a file cut
    short by a full disk has a header but not its last chunk or offset table)."""
    try:
        with open(path, "rb") as f:
            if f.read(4) != _EXR_MAGIC:
                return False
    except OSError:
        return False
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()  # clear it: the caller explains the failure
        return False
    try:
        line = inp.read_scanline(height - 1, 0, oiio.FLOAT)
        return line is not None and not inp.geterror()
    finally:
        inp.close()


def write_exr(path: Path, pixels: np.ndarray, channels: list[str], metadata: dict[str, Any],
              half: bool = True) -> None:
    """Write one EXR atomically (temporary name in the same folder, then rename).

    The temporary file is renamed only when OpenImageIO reports success for every step AND the file
    is there, non-empty and complete: a full disk makes OpenEXR write empty files and still report
    success. On any failure (or interrupt) the temporary file is removed and RenderError names the
    frame and the reason. ``pixels`` may be float16 (written as is into a half file: no conversion
    on this thread) or anything numpy can turn into float32.
    """
    check_frame_path(path)
    height, width, _ = pixels.shape
    spec = _image_spec(width, height, channels, metadata, half)
    tmp = temp_path(path)
    try:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            reason = (out.geterror() if out is not None else "") or oiio.geterror() or folder_reason(path.parent)
            raise RenderError(f"cannot open EXR for writing: {reason}", file=str(path),
                              hint="check that the output folder exists and can be written")
        data = pixels if pixels.dtype == np.float16 else pixels.astype(np.float32, copy=False)
        written = out.write_image(np.ascontiguousarray(data))
        write_error = out.geterror()
        closed = out.close()
        reason = write_error or out.geterror()
        if not (written and closed and tmp.is_file() and tmp.stat().st_size > 0 and _is_complete(tmp, height)):
            raise RenderError(f"writing EXR failed: {reason or folder_reason(path.parent)}", file=str(path),
                              hint="free space on the output disk (or choose another -o folder) and render again")
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise RenderError(f"cannot write EXR: {os_reason(exc)}", file=str(path),
                          hint="check the output folder and free space") from exc
    except BaseException:
        _discard(tmp)
        raise


def _discard(path: Path) -> None:
    """Remove a temporary file if it is there (its folder may be gone or not be a folder)."""
    try:
        path.unlink()
    except OSError:
        pass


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
    ``close``. ``stop`` ends it after an error or interrupt; a frame being written then either has
    its real name complete or no file at all.
    """

    def __init__(self, max_pending: int = 3) -> None:
        self._queue: queue.Queue = queue.Queue(maxsize=max_pending)
        self._error: BaseException | None = None
        self._dropping = False
        self._thread = threading.Thread(target=self._work, name="luces-exr-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._queue.get()
            if job is None:
                return
            if self._error is None and not self._dropping:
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

    def stop(self, keep_queued: bool) -> None:
        """End after an error or interrupt: write the queued frames or drop them, finish the one
        being written, and never raise (the caller's exception is the one to report)."""
        self._dropping = not keep_queued
        self._queue.put(None)
        self._thread.join()
