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
import os
import signal
import sys
import threading
import traceback
from types import FrameType

from .errors import LucesError

# name -> module with ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = {
    "render": "renderer.commands.render",
    "inspect": "renderer.commands.inspect",
    "quality": "renderer.commands.quality",
    "diff": "renderer.commands.diff",
    "preview": "renderer.commands.preview",
    "validate": "renderer.commands.validate",
    "convert": "renderer.commands.convert",
}
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, frame: FrameType | None) -> None:
    for sig in _SIGNALS:  # from now on a signal means "stop now"
        signal.signal(sig, _exit_now)
    raise Interrupted(signum)


def _exit_now(signum: int, frame: FrameType | None) -> None:
    os.write(2, b"luces: interrupted again: exiting without cleanup\n")
    os._exit(128 + signum)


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
    """Run one ``luces`` command: its exit code, or 1/2 for errors and 130/143 for interrupts."""
    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {sig: signal.signal(sig, _interrupt) for sig in _SIGNALS}
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    name = next((a for a in argv if a in COMMANDS), None)
    prefix = f"luces {name}" if name else "luces"
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        debug = args.debug
        return int(args.run(args) or 0)
    except LucesError as err:
        if debug:
            traceback.print_exc()
        print(f"{prefix}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt as exc:
        if debug:
            traceback.print_exc()
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"{prefix}: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
