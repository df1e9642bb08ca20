"""What an output folder already holds before a render writes into it.

Two things can be left there: temporary files of renders that died (kill -9, power loss), which
are removed with a note, and frames of the same pattern from an earlier render. Frames made with
another resolution, channel set or settings (their ``luces:settings`` metadata) would mix two
renders in one sequence, so the render refuses unless told to overwrite; with ``overwrite`` it
warns about those it will not rewrite.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import OpenImageIO as oiio

from ..errors import RenderError
from ..frames import pattern_regex
from .exr import temp_owner, this_host
from .sequence_lock import process_alive

def remove_dead_temps(folder: Path, warn: Callable[[str], None]) -> None:
    """Delete temporary frame files whose writing process no longer runs on this host."""
    removed, pids = 0, set()
    for entry in folder.iterdir() if folder.is_dir() else ():
        owner = temp_owner(entry.name)
        if owner is not None and not process_alive(*owner):
            try:
                entry.unlink()
            except FileNotFoundError:
                continue
            removed += 1
            pids.add(owner[1])
    if removed:
        warn(f"removed {removed} temporary files left in {folder} by renders that are no longer "
                    f"running (pid {', '.join(str(p) for p in sorted(pids))})")


def remove_own_temps(folder: Path) -> None:
    """Delete this process's temporary frame files (the last step of every exit path)."""
    for entry in folder.iterdir() if folder.is_dir() else ():
        owner = temp_owner(entry.name)
        if owner == (this_host(), os.getpid()):
            entry.unlink(missing_ok=True)


@dataclass(frozen=True)
class FrameKind:
    """What makes frames of one render belong together: resolution, channels and settings."""

    width: int
    height: int
    channels: frozenset[str]
    settings: dict[str, Any]

    def differences(self, other: "FrameKind") -> list[str]:
        """How ``other`` (an existing frame) differs from this render, in words."""
        out = []
        if (other.width, other.height) != (self.width, self.height):
            out.append(f"{other.width}x{other.height}, this render {self.width}x{self.height}")
        if other.channels != self.channels:
            out.append(f"channels {','.join(sorted(other.channels))}, this render {','.join(sorted(self.channels))}")
        keys = sorted(k for k in (self.settings.keys() | other.settings.keys()) - {"width", "height"}
                      if self.settings.get(k) != other.settings.get(k))
        if keys:
            out.append("settings " + ", ".join(f"{k} {other.settings.get(k)!r} (this render {self.settings.get(k)!r})"
                                               for k in keys))
        return out


def read_kind(path: Path) -> FrameKind | None:
    """The FrameKind of an existing EXR from its header only; None when it cannot be read."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()
        return None
    try:
        spec = inp.spec()
        try:
            settings = json.loads(spec.getattribute("luces:settings") or "{}")
        except (TypeError, ValueError):
            settings = {}
        return FrameKind(spec.width, spec.height, frozenset(spec.channelnames), settings)
    finally:
        inp.close()


def resume_reason(path: Path, expected: dict[str, str]) -> str | None:
    """For ``--resume``: None when ``path`` holds a frame of this job (its ``expected`` metadata,
    settings compared as JSON values), "" when there is no frame, else why it must be rendered again."""
    if not path.exists():
        return ""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        return f"{path.name} is not a readable EXR ({oiio.geterror() or 'no reason given'})"
    try:
        spec = inp.spec()
        found = {key: spec.getattribute(key) for key in expected}
    finally:
        inp.close()
    differs = [f"{key} {found[key]!r}, this job {want!r}" for key, want in expected.items()
               if key != "luces:settings" and found[key] != want]
    if "luces:settings" in expected:
        want = json.loads(expected["luces:settings"])
        try:
            have = json.loads(found["luces:settings"] or "")
        except (TypeError, ValueError):
            have = None
        if not isinstance(have, dict):
            differs.append("no luces:settings")
        else:
            keys = sorted(k for k in have.keys() | want.keys() if have.get(k) != want.get(k))
            differs += [f"{k} {have.get(k)!r}, this job {want.get(k)!r}" for k in keys]
    return f"{path.name}: " + "; ".join(differs) if differs else None


def check_existing(pattern: str, paths: list[Path], kind: FrameKind, overwrite: bool,
                   warn: Callable[[str], None], replaced: set[str] = frozenset()) -> None:
    """Refuse (RenderError) when the folder holds frames of ``pattern`` made by a render of another
    kind, unless ``overwrite``; then warn about those that ``paths`` will not replace. ``replaced``:
    names ``--resume`` has already reported it renders again, which are not refused."""
    folder = Path(pattern).parent
    regex = pattern_regex(pattern)
    rewritten = {p.name for p in paths}
    other: dict[str, str] = {}  # file name -> how it differs
    for entry in sorted(folder.iterdir()) if folder.is_dir() else ():
        if not regex.match(entry.name) or not entry.is_file() or entry.name in replaced:
            continue
        existing = read_kind(entry)
        why = ["not a readable EXR"] if existing is None else kind.differences(existing)
        if why:
            other[entry.name] = "; ".join(why)
    if not other:
        return
    first = next(iter(other.items()))
    if not overwrite:
        raise RenderError(f"{len(other)} existing frames of {Path(pattern).name} come from another render "
                          f"(first: {first[0]}: {first[1]})", file=str(folder),
                          hint="pass --overwrite to replace them, or render to another -o pattern")
    stale = [name for name in other if name not in rewritten]
    if stale:
        warn(f"{len(stale)} frames of {Path(pattern).name} in {folder} that this render does not "
                    f"rewrite stay from another render (first: {stale[0]}: {other[stale[0]]}); "
                    "delete them or render their frames too")
