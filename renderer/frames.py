"""Frame specs (``1:48``, ``1:48x2``, ``1,5,9``) and output patterns (``name.####.exr``, ``%04d``)."""
from __future__ import annotations

import re
from pathlib import Path

from .errors import UsageError
from .limits import MAX_FRAMES

_HASHES = re.compile(r"#+")
_PRINTF = re.compile(r"%0?(\d*)d")


def parse_frames(spec: str) -> list[float]:
    """Frames named by a usdrecord-style spec, in order, without repeats."""
    frames: list[float] = []
    try:
        for part in spec.split(","):
            part = part.strip()
            if ":" in part:
                rng, _, step_text = part.partition("x")
                lo_text, hi_text = rng.split(":")
                lo, hi = float(lo_text), float(hi_text)
                step = float(step_text) if step_text else 1.0
                if step <= 0 or hi < lo:
                    raise ValueError
                n = int(round((hi - lo) / step)) + 1
                if n + len(frames) > MAX_FRAMES:
                    raise UsageError(f"frame spec {spec!r} names more than {MAX_FRAMES} frames",
                                     hint="render long ranges in several runs")
                frames.extend(lo + i * step for i in range(n) if lo + i * step <= hi + 1e-9)
            elif part:
                frames.append(float(part))
    except ValueError:
        raise UsageError(f"bad frame spec {spec!r}", hint="use 1:48, 1:48x2 or 1,5,9") from None
    if not frames:
        raise UsageError(f"bad frame spec {spec!r}: no frames", hint="use 1:48, 1:48x2 or 1,5,9")
    return list(dict.fromkeys(frames))


def frame_label(frame: float) -> str:
    return str(int(frame)) if float(frame).is_integer() else f"{frame:g}"


def expand_pattern(pattern: str, frame: float) -> Path:
    """File name for one frame: ``####`` pads to as many digits as hashes, ``%04d`` as printf."""
    whole = int(round(frame))
    sub = "" if float(frame).is_integer() else f"{frame - int(frame):.3f}"[1:]
    if _HASHES.search(pattern):
        text = _HASHES.sub(lambda m: f"{whole:0{len(m.group())}d}{sub}", pattern, count=1)
    elif _PRINTF.search(pattern):
        text = _PRINTF.sub(lambda m: f"{whole:0{int(m.group(1) or 0)}d}{sub}", pattern, count=1)
    else:
        raise UsageError(f"output pattern {pattern!r} has no frame number",
                         hint="put #### or %04d where the frame number goes, e.g. out/shot.####.exr")
    return Path(text)


def pattern_regex(pattern: str) -> re.Pattern[str]:
    """Regex matching file names of a pattern, with the frame number as group 1."""
    name = Path(pattern).name
    m = _HASHES.search(name) or _PRINTF.search(name)
    if m is None:
        raise UsageError(f"pattern {pattern!r} has no frame number", hint="use #### or %04d")
    return re.compile(re.escape(name[:m.start()]) + r"(-?\d+(?:\.\d+)?)" + re.escape(name[m.end():]) + "$")


def outside_range_warning(frames: list[float], start: float, end: float) -> str | None:
    """A one-line note when frames lie outside the scene's time codes (values are held there)."""
    outside = [f for f in frames if f < start or f > end]
    if not outside:
        return None
    return (f"{len(outside)} of the frames ({frame_label(min(outside))}..{frame_label(max(outside))}) lie outside "
            f"the scene's time codes {frame_label(start)}..{frame_label(end)}: animated values are held there")
