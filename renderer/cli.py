"""The ``luces`` command: one subcommand per module, errors as one line and an exit code.

SIGINT and SIGTERM are turned into ``Interrupted`` (a KeyboardInterrupt) as the very first step
of ``main``, before any subcommand module (numpy, OpenImageIO, GL ...) is imported, so that an
interrupt at any moment unwinds through the same cleanup (temporary files, the sequence lock) and
ends as one line: ``interrupted``, exit code 130 for SIGINT and 143 for SIGTERM. A second signal
during that cleanup exits at once (the next render removes what is left).
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading
import traceback
from contextlib import contextmanager
from types import FrameType
from typing import Any, Iterator

from .errors import LucesError

# name -> module with ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = {
    "render": "renderer.commands.render",
    "batch": "renderer.commands.batch",
    "inspect": "renderer.commands.inspect",
    "quality": "renderer.commands.quality",
    "diff": "renderer.commands.diff",
    "preview": "renderer.commands.preview",
    "validate": "renderer.commands.validate",
    "convert": "renderer.commands.convert",
}
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _State:
    received: int | None = None  # the signal that interrupted this run, once one has
    holding = 0  # depth of deferred_signals() sections
    pending: int | None = None  # a signal that came while held


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, frame: FrameType | None) -> None:
    if _State.holding:
        _State.pending = _State.pending or signum
        return
    _State.received = signum
    for sig in _SIGNALS:  # from now on a signal means "stop now"
        signal.signal(sig, _exit_now)
    raise Interrupted(signum)


def _exit_now(signum: int, frame: FrameType | None) -> None:
    os.write(2, b"luces: interrupted again: exiting without cleanup\n")
    os._exit(128 + signum)


@contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the body runs, then act on one that came. For imports of
    libraries that catch an interrupt in their own module loading and print it (USD's Tf does),
    leaving half-initialised modules behind; a Ctrl-C then waits for the imports, well under a
    second."""
    _State.holding += 1
    try:
        yield
    finally:
        _State.holding -= 1
    if not _State.holding and _State.pending is not None and _State.received is None:
        _interrupt(_State.pending, None)


def _install_handlers() -> dict[int, Any]:
    """Our handler for SIGINT and SIGTERM (where not ignored, as in background jobs); the old ones."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, _interrupt) for sig in _SIGNALS if signal.getsignal(sig) is not signal.SIG_IGN}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser; imports every subcommand module (the slow part of start-up)."""
    parser = argparse.ArgumentParser(prog="luces", description="Headless renderer of dynamic lights and shadows.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        command = sub.add_parser(name, help=module.__doc__.strip().splitlines()[0],
                                 description=module.__doc__)
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
        module.add_arguments(command)
        command.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one ``luces`` command: its exit code, or 1/2 for errors and 130/143 for interrupts.

    Called with ``argv`` (scripts, tests) it puts the old signal handlers back; as the program
    (no ``argv``) it then ignores signals: the work is done and the process is exiting."""
    _State.received, _State.holding, _State.pending = None, 0, None
    handlers = _install_handlers()  # first: every import after this is interruptible
    try:
        return _run(sys.argv[1:] if argv is None else [str(a) for a in argv])
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler if argv is not None else signal.SIG_IGN)


def _run(argv: list[str]) -> int:
    """Parse and run; errors and interrupts as one line. Once a signal has arrived, whatever ends
    the run is reported as the interrupt: an interrupt inside a library (USD's Python bindings turn
    one into a TypeError) must not read as a bug."""
    name = next((a for a in argv if a in COMMANDS), None)
    prefix = f"luces {name}" if name else "luces"
    debug = "--debug" in argv
    try:
        with deferred_signals():
            parser = build_parser()
        args = parser.parse_args(argv)
        debug = args.debug
        if debug:  # the library's debug log too, e.g. USD's own diagnostics behind a located warning
            logging.basicConfig(format="luces: %(name)s: %(message)s")
            logging.getLogger("renderer").setLevel(logging.DEBUG)
        code = int(args.run(args) or 0)
        if _State.received is None:
            return code
    except BaseException as exc:
        interrupted = _State.received is not None or isinstance(exc, KeyboardInterrupt)
        if not interrupted and not isinstance(exc, LucesError):
            raise
        if debug:
            traceback.print_exc()
        if not interrupted:
            print(f"{prefix}: error: {exc}", file=sys.stderr)
            return exc.exit_code
    signum = _State.received or signal.SIGINT
    print(f"{prefix}: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
    return 128 + signum


if __name__ == "__main__":
    # Run the importable module's main, not this __main__ copy's: commands reach the signal state
    # through ``renderer.cli``, and there must be one.
    sys.exit(importlib.import_module("renderer.cli").main())
