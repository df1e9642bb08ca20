"""Comparing generated text files by content: structure exact, numbers within a tolerance.

Another CPU, or another build of numpy or usd-core, may print a float's last digit differently
(0.7725116138598741 against 0.772511613859874), so committed generated files are never compared
byte for byte with a fresh generator run.
"""
from __future__ import annotations

import math
import re

_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|[-+]?\b(?:inf|nan)\b")


def content_difference(expected: str, actual: str, rel: float = 1e-9, abs_tol: float = 1e-12) -> str | None:
    """None when the texts agree, else where they first differ: the text between numbers must be
    identical, and each pair of numbers equal within ``rel`` (relative) or ``abs_tol``."""
    pieces = [(_NUMBER.split(text), _NUMBER.findall(text)) for text in (expected, actual)]
    (words_a, numbers_a), (words_b, numbers_b) = pieces
    if words_a != words_b or len(numbers_a) != len(numbers_b):
        for line, (a, b) in enumerate(zip(expected.splitlines(), actual.splitlines()), start=1):
            if _NUMBER.sub("0", a) != _NUMBER.sub("0", b):
                return f"line {line} differs in structure: {a.strip()!r} vs {b.strip()!r}"
        return "the files differ in length"
    for a, b in zip(numbers_a, numbers_b):
        x, y = float(a), float(b)
        if not (x == y or (math.isnan(x) and math.isnan(y)) or math.isclose(x, y, rel_tol=rel, abs_tol=abs_tol)):
            return f"number {a} vs {b}"
    return None
