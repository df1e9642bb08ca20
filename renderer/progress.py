"""Progress for long commands: a rich bar with rate and ETA on a terminal, plain lines otherwise."""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import Iterator, Protocol

from rich.console import Console
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TaskProgressColumn, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)

console = Console(stderr=True)


class Reporter(Protocol):
    def advance(self, note: str = "") -> None: ...


class _Plain:
    """Non-TTY progress: one line per step, with rate and ETA (logs and CI read these)."""

    def __init__(self, label: str, total: int) -> None:
        self.label, self.total, self.done, self.start = label, total, 0, time.perf_counter()

    def advance(self, note: str = "") -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        print(f"{self.label} {self.done}/{self.total} {note} ({rate:.2f}/s, eta {eta:.0f}s)".replace("  ", " "),
              file=sys.stderr, flush=True)


class _Bar:
    def __init__(self, bar: Progress, task: int) -> None:
        self.bar, self.task = bar, task

    def advance(self, note: str = "") -> None:
        self.bar.update(self.task, advance=1, note=note)


class _Silent:
    def advance(self, note: str = "") -> None:
        pass


@contextmanager
def progress(label: str, total: int, enabled: bool = True) -> Iterator[Reporter]:
    """Yields a reporter with ``advance(note)``: a bar on a terminal, lines otherwise, or nothing."""
    if not enabled:
        yield _Silent()
    elif not console.is_terminal:
        yield _Plain(label, total)
    else:
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
                   TextColumn("[cyan]{task.fields[note]}"),
                   TimeElapsedColumn(), TimeRemainingColumn())
        with Progress(*columns, console=console) as bar:
            yield _Bar(bar, bar.add_task(label, total=total, note=""))
