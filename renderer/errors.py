"""Error types the CLI turns into one-line messages and exit codes.

Every user-facing failure carries *where* (file, USD prim path or JSON pointer) and a *hint*
saying what to do, so the CLI can print it without a traceback.
"""
from __future__ import annotations


class LucesError(Exception):
    """Base of all expected failures. ``exit_code`` is what the CLI returns."""

    exit_code = 1

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None,
                 hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.file = file
        self.where = where
        self.hint = hint

    def __str__(self) -> str:
        location = ":".join(str(p) for p in (self.file, self.where) if p)
        text = f"{location}: {self.message}" if location else self.message
        return f"{text} ({self.hint})" if self.hint else text


class SceneError(LucesError):
    """The scene file cannot be read or holds values Luces cannot use."""


class ShaderError(LucesError):
    """A shader failed to load, compile or link; ``line`` points into ``file``."""

    def __init__(self, message: str, *, file: str, line: int | None = None, log: str = "",
                 hint: str | None = None) -> None:
        super().__init__(message, file=file, where=str(line) if line else None, hint=hint)
        self.line = line
        self.log = log


class RenderError(LucesError):
    """The GL context, the GPU memory or the output cannot do what was asked."""


class UsageError(LucesError):
    """Bad command-line arguments (exit code 2, like argparse)."""

    exit_code = 2
