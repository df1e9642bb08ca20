"""Generated parts of the Markdown docs.

Each script owns the text between ``<!-- name:begin -->`` and ``<!-- name:end -->`` of a file and
rewrites only that, re-reading the file just before it writes, so that the sections other scripts
wrote meanwhile stay as they are.
"""
from __future__ import annotations

import datetime
import platform
import re
from pathlib import Path

SECTION = re.compile(r"<!-- ([\w-]+):begin -->.*?<!-- \1:end -->", re.S)


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def sections(text: str) -> dict[str, str]:
    """Every marked section of ``text`` by name, markers included, in the order they come."""
    return {m.group(1): m.group(0) for m in SECTION.finditer(text)}


def write_section(path: Path, name: str, body: str, new_file: str = "", must_exist: bool = False) -> None:
    """Put ``body`` between the markers of section ``name`` in ``path``: where the section was, or
    appended (to ``new_file`` when ``path`` does not exist yet; an error if ``must_exist``)."""
    begin, end = markers(name)
    block = f"{begin}\n{body}\n{end}"
    current = path.read_text() if path.exists() else new_file
    if begin in current and end in current:
        head, rest = current.split(begin, 1)
        updated = head + block + rest.split(end, 1)[1]
    elif must_exist:
        raise SystemExit(f"{path}: markers {begin} ... {end} missing")
    else:
        updated = (current.rstrip("\n") + "\n\n" if current.strip() else "") + block + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(updated)


def made_by(command: str, size: tuple[int, int], gl_renderer: str) -> str:
    """A benchmark section's provenance line: the command, the date, the image size, the machine
    and the GL renderer string."""
    return (f"Made by `{command}` on {datetime.date.today()} at {size[0]}x{size[1]}; {platform.machine()}, "
            f"GL renderer `{gl_renderer}`.")
