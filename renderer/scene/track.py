"""Time-sampled values: the one way anything in a Scene changes over time."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

LINEAR = "linear"
HELD = "held"


@dataclass(frozen=True)
class Track:
    """Samples of one value over time codes.

    ``times`` is strictly increasing; ``values`` has one row per time. Between samples the value
    is interpolated linearly (``LINEAR``) or held from the previous sample (``HELD``, used for
    booleans and USD's held interpolation); outside the sampled range it is held.
    """

    times: np.ndarray
    values: np.ndarray
    interpolation: str = LINEAR

    @staticmethod
    def constant(value: Any) -> "Track":
        v = np.asarray(value)
        held = v.dtype.kind == "b"
        return Track(np.zeros(1), v[None, ...].astype(bool if held else np.float64),
                     HELD if held else LINEAR)

    @staticmethod
    def sampled(times: Any, values: Any, interpolation: str = LINEAR) -> "Track":
        t = np.asarray(times, dtype=np.float64)
        v = np.asarray(values)
        if t.ndim != 1 or len(t) == 0 or len(t) != len(v):
            raise ValueError(f"a track needs as many values as times (got {len(t)} times, {len(v)} values)")
        if np.any(np.diff(t) <= 0):
            raise ValueError("time samples must be strictly increasing (found duplicated or out-of-order times)")
        if v.dtype.kind == "b":
            interpolation = HELD
        else:
            v = v.astype(np.float64)
        return Track(t, v, interpolation)

    @property
    def is_animated(self) -> bool:
        return len(self.times) > 1 and not all(np.array_equal(self.values[0], v) for v in self.values[1:])

    def at(self, t: float) -> Any:
        """Value at time code ``t`` (numpy array, or a Python scalar for 0-d values)."""
        times, values = self.times, self.values
        if len(times) == 1 or t <= times[0]:
            out = values[0]
        elif t >= times[-1]:
            out = values[-1]
        else:
            i = int(np.searchsorted(times, t, side="right")) - 1
            if self.interpolation == HELD or times[i] == t:
                out = values[i]
            else:
                w = (t - times[i]) / (times[i + 1] - times[i])
                out = values[i] * (1.0 - w) + values[i + 1] * w
        return out.item() if np.ndim(out) == 0 else out

    def changes_between(self, t0: float, t1: float) -> bool:
        """True when the value at ``t1`` may differ from the value at ``t0``."""
        if not self.is_animated:
            return False
        lo, hi = min(t0, t1), max(t0, t1)
        inside = (self.times > lo) & (self.times < hi)
        if np.any(inside):
            return True
        return not np.array_equal(np.asarray(self.at(t0)), np.asarray(self.at(t1)))
