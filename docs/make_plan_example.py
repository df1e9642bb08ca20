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
PLAN_MD = ROOT / "docs" / "plan.md"
BEGIN, END = "<!-- example:begin -->", "<!-- example:end -->"
SCENE = "scenes/courtyard.usda"


def inspect(*args: str) -> str:
    """What `luces inspect` prints (the readable form goes to the console, stderr; --json to stdout)."""
    run = subprocess.run([sys.executable, "-m", "renderer.cli", "inspect", SCENE, *args], cwd=ROOT,
                         capture_output=True, text=True, check=True, env={**os.environ, "COLUMNS": "200"})
    return (run.stdout if "--json" in args else run.stderr).rstrip("\n")


def example() -> str:
    return "\n".join([
        BEGIN,
        f"`luces inspect {SCENE} --frames 1:4`:", "",
        "```text", inspect("--frames", "1:4"), "```", "",
        f"`luces inspect {SCENE} --frames 1:2 --json`:", "",
        "```json", inspect("--frames", "1:2", "--json"), "```",
        END])


def main() -> None:
    text = PLAN_MD.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{PLAN_MD}: markers {BEGIN} ... {END} missing")
    head, rest = text.split(BEGIN, 1)
    PLAN_MD.write_text(head + example() + rest.split(END, 1)[1])


if __name__ == "__main__":
    main()
