"""Shadow-map error against run time: writes the '## Shadow maps' section of docs/ACCURACY.md and
docs/images/shadow_quality.png (run: python benchmarks/shadow_quality.py).

Sweeps shadow-map size (256 ... 4096) and filter (hard, PCF 2x2 taps, PCF 4x4 taps, PCSS) on the
four reference scenes at 320x180 and measures, against the exact reference (Embree):
- mismatch %: pixels whose per-light visibility is on the other side of 0.5, outside a band
  around the reference's true shadow edges (its edge mask dilated by one pixel) and where the
  reference is defined (not NaN), pooled over every shadowed light;
- beauty RMSE relative to the reference beauty's RMS;
- ms per shadow pass (one atlas tile, median) and ms per frame (shadow passes + main pass +
  readback, median), each fenced with ctx.finish().

The metric functions are also what tests/test_shadows.py asserts with.
"""
from __future__ import annotations

import argparse
import datetime
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BEGIN, END = "<!-- shadows:begin -->", "<!-- shadows:end -->"
SCENES = ("courtyard.usda", "shadow_box.usda", "pillar_ring.usda", "spot_table.usda")
SIZES = (256, 512, 1024, 2048, 4096)
FILTERS = (("hard", "hard", 2), ("pcf", "pcf", 2), ("pcf-wide", "pcf", 4), ("pcss", "pcss", 2))
DEFAULT = ("pcf", 1024)  # the defaults of ShadowSettings: filter pcf, kernel 2, resolution 1024


def _shift(mask: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``mask`` moved by (dy, dx) pixels, False where nothing moved in."""
    out = np.zeros_like(mask)
    h, w = mask.shape
    out[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = \
        mask[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
    return out


def _dilate(mask: np.ndarray) -> np.ndarray:
    out = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out |= _shift(mask, dy, dx)
    return out


def edge_band(reference: np.ndarray) -> np.ndarray:
    """The reference's true shadow edges (defined pixels with a defined 8-neighbour on the other
    side of 0.5), dilated by one pixel."""
    defined = ~np.isnan(reference)
    lit = defined & (reference > 0.5)
    edge = np.zeros_like(defined)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            edge |= defined & _shift(defined, dy, dx) & (_shift(lit, dy, dx) != lit)
    return _dilate(edge)


@dataclass(frozen=True)
class Mismatch:
    bad: int  # compared pixels whose visibility is on the wrong side of 0.5
    compared: int  # defined pixels outside the edge band
    shadowed: int  # compared pixels the reference has in shadow

    @property
    def fraction(self) -> float:
        return self.bad / max(self.compared, 1)

    def __add__(self, other: "Mismatch") -> "Mismatch":
        return Mismatch(self.bad + other.bad, self.compared + other.compared, self.shadowed + other.shadowed)


def visibility_mismatch(visibility: np.ndarray, reference: np.ndarray) -> Mismatch:
    """Compare a rendered visibility AOV channel (H, W) with the reference's (NaN: not applicable)."""
    use = ~np.isnan(reference) & ~edge_band(reference)
    truth = reference > 0.5
    bad = use & ((visibility > 0.5) != truth)
    return Mismatch(int(bad.sum()), int(use.sum()), int((use & ~truth).sum()))


def relative_rmse(beauty: np.ndarray, reference: np.ndarray) -> float:
    """RMS of the RGB difference over the reference's RMS (both (H, W, >=3))."""
    diff = beauty[..., :3].astype(np.float64) - reference[..., :3]
    return float(np.sqrt(np.mean(diff ** 2)) / max(np.sqrt(np.mean(reference[..., :3].astype(np.float64) ** 2)),
                                                    1e-30))
