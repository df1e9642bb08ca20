"""One render per output sequence: a lock file beside the frames.

``.<pattern>.luces.lock`` (the pattern's name without ``.exr``, its frame number as one ``#``)
holds the pid, host, start time and command of the render writing that sequence, so a second
render into it stops with a message naming the first. A lock whose process is gone (same host,
pid not running) is taken over with a note. The lock is created complete (written under a
temporary name, then hard-linked into place), so a reader never sees a half-written one.
"""
from __future__ import annotations

import json
import os
import shlex
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import Callable

from ..errors import RenderError
from ..frames import sequence_stem
from .exr import os_reason, this_host

_HINT = "wait for it to finish or render to another -o pattern; if no such render is running, delete the lock file"


def lock_path(pattern: str) -> Path:
    """Where the lock of the sequence ``pattern`` lives."""
    return Path(pattern).parent / f".{sequence_stem(pattern)}.luces.lock"


def process_alive(host: str, pid: int) -> bool:
    """Whether ``pid`` runs on ``host``; processes on other hosts count as alive (we cannot tell)."""
    if host != this_host():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(path: Path) -> dict | None:
    """The lock's record, or None when there is no lock file (any more)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise RenderError(f"cannot read the sequence lock: {os_reason(exc)}", file=str(path), hint=_HINT) from exc
    try:
        record = json.loads(text)
        int(record["pid"]), str(record["host"])
        return record
    except (ValueError, KeyError, TypeError):
        raise RenderError("the sequence lock file is not one Luces wrote", file=str(path), hint=_HINT) from None


def _describe(record: dict) -> str:
    return (f"pid {record['pid']} on host {record['host']}, started {record.get('started', '?')}, "
            f"command: {record.get('command', '?')}")


class SequenceLock:
    """Context manager holding the lock of one output sequence for this process."""

    def __init__(self, path: Path, warn: Callable[[str], None]) -> None:
        self.path, self.warn = path, warn
        self.record = {"pid": os.getpid(), "host": this_host(), "started": time.strftime("%Y-%m-%d %H:%M:%S %z"),
                       "command": shlex.join(sys.argv)}
        self.held = False

    def __enter__(self) -> "SequenceLock":
        self.acquire()
        return self

    def __exit__(self, kind: type | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.release()

    def acquire(self) -> None:
        """Create the lock, take over a dead process's, or raise RenderError naming the holder."""
        staging = self.path.with_name(f"{self.path.name}.{os.getpid()}.new")
        try:
            staging.write_text(json.dumps(self.record))
            for _ in range(3):  # a race with another render taking over a stale lock: look again
                try:
                    os.link(staging, self.path)
                    self.held = True
                    return
                except FileExistsError:
                    pass
                holder = _holder(self.path)
                if holder is None:
                    continue
                if process_alive(str(holder["host"]), int(holder["pid"])):
                    raise RenderError(f"another render is writing this sequence ({_describe(holder)})",
                                      file=str(self.path), hint=_HINT)
                self._take_over(holder)
            raise RenderError("could not take the sequence lock: other renders keep replacing it",
                              file=str(self.path), hint=_HINT)
        except OSError as exc:  # no hard links on this file system, no space, ...
            raise RenderError(f"cannot create the sequence lock: {os_reason(exc)}", file=str(self.path),
                              hint="check the output folder: free space and permissions") from exc
        finally:
            staging.unlink(missing_ok=True)

    def _take_over(self, stale: dict) -> None:
        """Move a dead process's lock aside (only one contender's rename succeeds) and drop it."""
        aside = self.path.with_name(f"{self.path.name}.{os.getpid()}.stale")
        try:
            os.rename(self.path, aside)
        except FileNotFoundError:
            return  # another render moved it first
        moved = _holder(aside)
        if moved is not None and (moved["pid"], moved["host"]) != (stale["pid"], stale["host"]):
            os.rename(aside, self.path)  # a live render's fresh lock, taken over just before us: give it back
            return
        aside.unlink(missing_ok=True)
        self.warn(f"took over the lock {self.path} of a render that is no longer running "
                    f"({_describe(stale)})")

    def release(self) -> None:
        """Remove the lock if this process still holds it."""
        if not self.held:
            return
        self.held = False
        try:
            holder = _holder(self.path)
        except RenderError:
            return
        if holder is not None and (holder["pid"], holder["host"]) == (self.record["pid"], self.record["host"]):
            self.path.unlink(missing_ok=True)
