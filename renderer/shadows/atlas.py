"""Where each shadow tile lies in the one depth atlas, and what the atlas costs: decided by the
plan before any GL (renderer/gl/shadows.py allocates it)."""
from __future__ import annotations

import math
from dataclasses import dataclass

DEFAULT_BUDGET_BYTES = 256 * 1024 * 1024
BYTES_PER_TEXEL = 4


@dataclass(frozen=True)
class Tile:
    x: int
    y: int
    size: int


def pack_tiles(sizes: list[int]) -> tuple[int, list[Tile]]:
    """Shelf-pack square tiles (largest first) into the smallest power-of-two square atlas."""
    if not sizes:
        return 0, []
    area = sum(s * s for s in sizes)
    side = 2 ** math.ceil(math.log2(max(max(sizes), math.sqrt(area))))
    while True:
        order = sorted(range(len(sizes)), key=lambda i: -sizes[i])
        tiles: list[Tile | None] = [None] * len(sizes)
        x = y = shelf = 0
        fits = True
        for i in order:
            s = sizes[i]
            if x + s > side:
                x, y, shelf = 0, y + shelf, 0
            if y + s > side:
                fits = False
                break
            tiles[i] = Tile(x, y, s)
            x, shelf = x + s, max(shelf, s)
        if fits:
            return side, [t for t in tiles if t is not None]
        side *= 2
