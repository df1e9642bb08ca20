"""Frame specs (``1:48``, ``1:48x2``, ``1,5,9``) and output patterns (``name.####.exr``, ``%04d``).

File names hold the frame rounded to thousandths: a whole frame as its padded number
(``shot.0012.exr``), any other as the padded whole part, a dot and three decimals
(``shot.0001.500.exr`` for 1.5, ``shot.-001.250.exr`` for -1.25), so names never collide and
sort within each whole frame.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from .errors import UsageError
from .limits import MAX_FRAMES

_HASHES = re.compile(r"#+")
_PRINTF = re.compile(r"%0?(\d*)d")
_SPEC_HINT = "use 1:48, 1:48x2 or 1,5,9 with finite numbers"
OUTPUT_SUFFIX = ".exr"


def _number(text: str, spec: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise UsageError(f"bad frame spec {spec!r}: {text.strip()!r} is not a finite number", hint=_SPEC_HINT)
    return value


def parse_frames(spec: str) -> list[float]:
    """Frames named by a usdrecord-style spec, in order, without repeats."""
    frames: list[float] = []
    try:
        for part in spec.split(","):
            part = part.strip()
            if ":" in part:
                rng, _, step_text = part.partition("x")
                lo_text, hi_text = rng.split(":")
                lo, hi = _number(lo_text, spec), _number(hi_text, spec)
                step = _number(step_text, spec) if step_text else 1.0
                if step <= 0 or hi < lo:
                    raise ValueError
                n = int(round((hi - lo) / step)) + 1
                if n + len(frames) > MAX_FRAMES:
                    raise UsageError(f"frame spec {spec!r} names more than {MAX_FRAMES} frames",
                                     hint="render long ranges in several runs")
                frames.extend(lo + i * step for i in range(n) if lo + i * step <= hi + 1e-9)
            elif part:
                frames.append(_number(part, spec))
    except ValueError:
        raise UsageError(f"bad frame spec {spec!r}", hint=_SPEC_HINT) from None
    if not frames:
        raise UsageError(f"bad frame spec {spec!r}: no frames", hint=_SPEC_HINT)
    return list(dict.fromkeys(frames))


def frame_label(frame: float) -> str:
    return str(int(frame)) if float(frame).is_integer() else f"{frame:g}"


def _frame_text(frame: float, digits: int) -> str:
    """The frame as a file name holds it: padded whole part, then ``.ddd`` unless whole."""
    thousandths = round(float(frame) * 1000)
    whole, fraction = divmod(abs(thousandths), 1000)
    text = f"-{whole:0{max(digits - 1, 0)}d}" if thousandths < 0 else f"{whole:0{digits}d}"
    return f"{text}.{fraction:03d}" if fraction else text


def expand_pattern(pattern: str, frame: float) -> Path:
    """File name for one frame: ``####`` pads to as many digits as hashes, ``%04d`` as printf."""
    if _HASHES.search(pattern):
        text = _HASHES.sub(lambda m: _frame_text(frame, len(m.group())), pattern, count=1)
    elif _PRINTF.search(pattern):
        text = _PRINTF.sub(lambda m: _frame_text(frame, int(m.group(1) or 0)), pattern, count=1)
    else:
        raise UsageError(f"output pattern {pattern!r} has no frame number",
                         hint="put #### or %04d where the frame number goes, e.g. out/shot.####.exr")
    return Path(text)


def output_paths(pattern: str, frames: list[float]) -> list[Path]:
    """The EXR file of each frame; refuses other extensions and frames that would share a file."""
    if not pattern.lower().endswith(OUTPUT_SUFFIX):
        raise UsageError(f"output pattern {pattern!r} does not end in {OUTPUT_SUFFIX}: Luces writes only OpenEXR",
                         hint="name the output like out/shot.####.exr and convert the frames afterwards")
    paths: list[Path] = []
    seen: dict[Path, float] = {}
    for frame in frames:
        path = expand_pattern(pattern, frame)
        if path in seen:
            raise UsageError(f"frames {seen[path]:g} and {frame:g} would both be written to {path.name}",
                             hint="file names keep frames to 3 decimals: use frames at least 0.001 apart")
        seen[path] = frame
        paths.append(path)
    return paths


def sequence_stem(pattern: str) -> str:
    """The pattern's file name without its extension, the frame number as one ``#``: the same for
    ``shot.####.exr`` and ``shot.%04d.exr``, which name the same files."""
    name = Path(pattern).name
    m = _HASHES.search(name) or _PRINTF.search(name)
    if m is None:
        raise UsageError(f"pattern {pattern!r} has no frame number", hint="use #### or %04d")
    stem = name[:m.start()] + "#" + name[m.end():]
    return stem[:-len(OUTPUT_SUFFIX)] if stem.lower().endswith(OUTPUT_SUFFIX) else stem


def pattern_regex(pattern: str) -> re.Pattern[str]:
    """Regex matching file names of a pattern, with the frame number as group 1."""
    name = Path(pattern).name
    m = _HASHES.search(name) or _PRINTF.search(name)
    if m is None:
        raise UsageError(f"pattern {pattern!r} has no frame number", hint="use #### or %04d")
    return re.compile(re.escape(name[:m.start()]) + r"(-?\d+(?:\.\d{3})?)" + re.escape(name[m.end():]) + "$")


def outside_range_warning(frames: list[float], start: float, end: float) -> str | None:
    """A one-line note when frames lie outside the scene's time codes (values are held there)."""
    outside = [f for f in frames if f < start or f > end]
    if not outside:
        return None
    return (f"{len(outside)} of the frames ({frame_label(min(outside))}..{frame_label(max(outside))}) lie outside "
            f"the scene's time codes {frame_label(start)}..{frame_label(end)}: animated values are held there")
