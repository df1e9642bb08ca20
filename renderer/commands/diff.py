"""Compare two rendered sequences (or images) frame by frame, with idiff's thresholds and exit codes.

REF and TEST are each a pattern (shot.####.exr, shot.%04d.exr), a folder holding one sequence, or one
image. Exit code: 0 ok, 1 warn, 2 fail, 3 resolution or channels differ, 4 frames missing or unreadable.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from ..errors import UsageError
from ..io.exr import check_writable
from ..tools.diff import STATUS, SequenceDiff, Thresholds, diff_sequences, metadata_summary

_STYLE = {"ok": "green", "warn": "yellow", "fail": "red", "size": "magenta", "missing": "magenta"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("ref", help="reference: pattern, folder or image")
    parser.add_argument("test", help="test: pattern, folder or image")
    limits = parser.add_argument_group("thresholds (as idiff)")
    default = Thresholds()
    limits.add_argument("--fail", type=float, default=default.fail, metavar="VAL",
                        help="a value fails when its abs error is over VAL (default %(default)g)")
    limits.add_argument("--failpercent", type=float, default=default.fail_percent, metavar="PCT",
                        help="a frame passes with up to PCT %% of its pixels failing (default 0)")
    limits.add_argument("--hardfail", type=float, default=default.hard_fail, metavar="VAL",
                        help="a frame fails when any error is over VAL (default inf)")
    limits.add_argument("--failrelative", type=float, default=default.fail_relative, metavar="VAL",
                        help="...and its error relative to the mean of |ref| and |test| is over VAL (default 0)")
    limits.add_argument("--warn", type=float, default=default.warn, metavar="VAL",
                        help="a value warns when its abs error is over VAL (default %(default)g)")
    limits.add_argument("--warnpercent", type=float, default=default.warn_percent, metavar="PCT",
                        help="a frame passes with up to PCT %% of its pixels warning (default 0)")
    limits.add_argument("--hardwarn", type=float, default=default.hard_warn, metavar="VAL",
                        help="a frame warns when any error is over VAL (default inf)")
    limits.add_argument("--warnrelative", type=float, default=default.warn_relative, metavar="VAL",
                        help="relative threshold of warnings (default 0)")
    parser.add_argument("--no-flip", action="store_true", help="skip HDR-FLIP (the slowest measure)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON instead of the table")
    parser.add_argument("--report", type=Path, metavar="DIR",
                        help="write an HTML report (DIR/index.html, with DIR/img/ and DIR/exr/ beside it) with "
                             "thumbnails, plots and difference EXRs; DIR is made if missing. An existing file or a "
                             "folder that cannot be written is refused before comparing (exit code 2, as for other "
                             "bad arguments: 1 would read as 'warn')")
    parser.add_argument("--top", type=int, default=20, metavar="N", help="rows in the table (worst first)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress, no table; only the exit code")


def run(args: argparse.Namespace) -> int:
    thresholds = Thresholds(fail=args.fail, fail_percent=args.failpercent, hard_fail=args.hardfail,
                            fail_relative=args.failrelative, warn=args.warn, warn_percent=args.warnpercent,
                            hard_warn=args.hardwarn, warn_relative=args.warnrelative)
    report = None
    if args.report is not None:
        from ..tools.diff_report import Report

        check_writable(args.report, UsageError, hint="--report takes a folder name, e.g. --report diff-report")
        report = Report(args.report)
    result = diff_sequences(args.ref, args.test, thresholds, flip=not args.no_flip,
                            on_frame=report.add if report else None, show_progress=not args.quiet)
    if report is not None:
        page = report.finish(result)
        if not args.quiet:
            print(f"report: {page}", file=sys.stderr)
    if args.json:
        print(result.to_json())
    elif not args.quiet:
        print_summary(result, args.top)
    return result.code


def _number(value: float | None, fmt: str = ".4g") -> str:
    if value is None:
        return "-"
    return "inf" if math.isinf(value) else format(value, fmt)


def print_summary(result: SequenceDiff, top: int, console: Console | None = None) -> None:
    """The worst frames as a table, then metadata differences and one verdict line."""
    console = console or Console(width=None if sys.stdout.isatty() else 200)  # logs: no wrapped cells
    table = Table(title=f"{result.test} vs {result.ref}", title_justify="left")
    for name in ("frame", "status", "max error", "at x,y,ch", "mean", "RMSE", "PSNR", "relMSE", "% fail", "FLIP",
                 "notes"):
        table.add_column(name, justify="left" if name in ("frame", "status", "notes") else "right",
                         no_wrap=name != "notes")
    worst = result.worst_first()
    for f in worst[:top]:
        at = f"{f.max_pixel[0]},{f.max_pixel[1]},{f.max_pixel[2]}" if f.max_error > 0 else "-"
        table.add_row(f.label, f"[{_STYLE[f.status]}]{f.status}", _number(f.max_error if f.channels else None), at,
                      _number(f.mean_error), _number(f.rmse),
                      _number(f.psnr, ".2f"), _number(f.rel_mse), _number(100 * f.fail_share, ".3g"),
                      _number(f.flip), "; ".join(f.problems))
    console.print(table)
    if len(worst) > top:
        console.print(f"... and {len(worst) - top} more frames")
    for d, count in metadata_summary(result.frames):
        console.print(f"metadata [bold]{d.key}[/bold]: {d.ref!r} vs {d.test!r} ({count} frames)", highlight=False)
    counts = {s: sum(f.status == s for f in result.frames) for s in STATUS.values()}
    tally = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    verdict = STATUS[result.code].upper()
    console.print(f"[{_STYLE[STATUS[result.code]]}]{verdict}[/]: {len(result.frames)} frames ({tally or 'none found'})")
