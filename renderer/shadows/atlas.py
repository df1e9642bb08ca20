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


def _place(sizes: list[int], width: int, height: int) -> list[Tile] | None:
    """Square tiles (largest first) each in the first free rectangle (top to bottom, left to right)
    it fits, which it splits into the strip right of it, as high as the tile, and the rest below
    (guillotine packing: power-of-two tiles fill it without gaps); None when they do not fit."""
    free = [(0, 0, width, height)]
    tiles: list[Tile | None] = [None] * len(sizes)
    for i in sorted(range(len(sizes)), key=lambda i: -sizes[i]):
        s = sizes[i]
        spot = next((r for r in sorted(free, key=lambda r: (r[1], r[0])) if r[2] >= s and r[3] >= s), None)
        if spot is None:
            return None
        x, y, w, h = spot
        free.remove(spot)
        free += [r for r in ((x + s, y, w - s, s), (x, y + s, w, h - s)) if r[2] > 0 and r[3] > 0]
        tiles[i] = Tile(x, y, s)
    return [t for t in tiles if t is not None]


def pack_tiles(sizes: list[int]) -> tuple[int, int, list[Tile]]:
    """Pack square tiles into the smallest power-of-two atlas as wide as it is high or twice as
    wide (a 4096 tile and eight 1024 ones take 8192x4096, not 8192^2): (width, height, tiles)."""
    if not sizes:
        return 0, 0, []
    area = sum(s * s for s in sizes)
    width = 2 ** math.ceil(math.log2(max(max(sizes), math.sqrt(area / 2))))
    while True:
        for height in (width // 2, width):
            tiles = _place(sizes, width, height) if height >= max(sizes) else None
            if tiles is not None:
                return width, height, tiles
        width *= 2
