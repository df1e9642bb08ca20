"""Render many render jobs as one pool of work, locally or on a Dask cluster, with a summary table.

Each JOB.json follows schemas/job.schema.json (a scene, its frames, output and settings). A broken
job is reported with its located error; the others render. Exit code 0 when every frame of every
job was written, else 1.
"""
from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from ..errors import UsageError
from ..progress import console
from .render import add_cluster_arguments, cluster_client, cluster_request, print_failures, warn


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("jobs", nargs="+", metavar="JOB.json", help="render jobs (schemas/job.schema.json)")
    parser.add_argument("--report", metavar="report.json", help="also write the summary as JSON")
    parser.add_argument("--resume", action="store_true", help="skip frames already written by the same job")
    parser.add_argument("--fail-fast", action="store_true", help="stop everything at the first failed frame")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing frames that another render made (as luces render --overwrite)")
    add_cluster_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from ..batch_jobs import batch
    from rich.table import Table

    logging.basicConfig(level=logging.WARNING, format="luces: %(message)s")
    report = Path(args.report) if args.report else None
    if report is not None and report.is_dir():
        raise UsageError("the report path is a folder", file=str(report), hint="name a .json file")
    workers, scheduler, gpus = cluster_request(args)
    if gpus and workers is None and scheduler is None:
        raise UsageError("luces batch renders on one GPU in-process", hint="pass --workers N with --gpus")
    with cluster_client(workers, scheduler, gpus) as client:
        outcomes = batch(args.jobs, client, resume=args.resume, fail_fast=args.fail_fast, overwrite=args.overwrite,
                         chunk=args.chunk, show_progress=not args.quiet, warn=warn)
    table = Table(title=f"{len(outcomes)} jobs", title_justify="left")
    for column in ("job", "done", "failed", "skipped", "seconds", "error"):
        table.add_column(column, overflow="fold")
    for o in outcomes:
        table.add_row(Path(o.job).name, f"{len(o.result.files)}/{o.frames}", str(len(o.result.failed)),
                      str(len(o.result.resumed)), f"{o.seconds:.1f}", o.error or "-")
    console.print(table)
    failed = [(Path(o.job).name, f) for o in outcomes for f in o.result.failed]
    if failed:
        print_failures([f for _, f in failed], [job for job, _ in failed])
    code = 0 if all(o.ok for o in outcomes) else 1
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(json.dumps({"exit_code": code, "jobs": [o.as_dict() for o in outcomes]}, indent=2) + "\n")
    return code
