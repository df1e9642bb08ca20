"""Writes the limits table of docs/reliability.md from renderer/limits.py
(run: python docs/make_reliability.py; --check exits 1 if the doc is stale)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.doc_sections import markers, sections, write_section  # noqa: E402
from renderer.limits import LIMITS  # noqa: E402

DOC = ROOT / "docs" / "reliability.md"
SECTION = "limits"


def table() -> str:
    rows = ["| limit | value | what | why |", "|---|---|---|---|"]
    for limit in LIMITS:
        value = f"{limit.value:,.0f}" if float(limit.value).is_integer() and limit.value < 1e12 else f"{limit.value:g}"
        rows.append(f"| `{limit.name}` | {value} | {limit.what} | {limit.why} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/reliability.md is out of date")
    args = parser.parse_args(argv)
    begin, end = markers(SECTION)
    wanted = f"{begin}\n{table()}\n{end}"
    if args.check:
        found = sections(DOC.read_text()).get(SECTION)
        if found != wanted:
            print(f"{DOC}: the limits table is stale: run python docs/make_reliability.py", file=sys.stderr)
            return 1
        return 0
    write_section(DOC, SECTION, table(), must_exist=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
