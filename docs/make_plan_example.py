"""Writes the example of docs/plan.md: `luces inspect` of the demo, run for real
(run: python docs/make_plan_example.py).

The readable form of frames 1..4 and the JSON of frames 1..2 go between <!-- example:begin -->
and <!-- example:end -->; the rest of docs/plan.md is left as it is.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import write_section  # noqa: E402

PLAN_MD = ROOT / "docs" / "plan.md"
SCENE = "scenes/courtyard.usda"


def inspect(*args: str) -> str:
    """What `luces inspect` prints on stdout (the readable form, or the JSON with --json)."""
    run = subprocess.run([sys.executable, "-m", "renderer.cli", "inspect", SCENE, *args], cwd=ROOT,
                         capture_output=True, text=True, check=True, env={**os.environ, "COLUMNS": "200"})
    return run.stdout.rstrip("\n")


def example() -> str:
    return "\n".join([
        f"`luces inspect {SCENE} --frames 1:4`:", "",
        "```text", inspect("--frames", "1:4"), "```", "",
        f"`luces inspect {SCENE} --frames 1:2 --json`:", "",
        "```json", inspect("--frames", "1:2", "--json"), "```"])


def main() -> None:
    write_section(PLAN_MD, "example", example(), must_exist=True)


if __name__ == "__main__":
    main()
