"""The ``luces`` command: one subcommand per module, errors as one line and an exit code."""
from __future__ import annotations

import argparse
import importlib
import sys
import traceback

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


def build_parser() -> argparse.ArgumentParser:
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
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except LucesError as err:
        if args.debug:
            traceback.print_exc()
        print(f"luces {args.command}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"luces {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
