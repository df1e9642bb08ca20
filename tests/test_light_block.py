"""The light block's layout (no GL): lights without a shadow map first, and the header says how many,
so that the main pass shades them in a loop without shadow lookups (shaders/surface.frag)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import renderer
from renderer.gl.light_block import FLOATS_PER_LIGHT, HEADER_BYTES, ShadowSlot, light_record, pack

COURTYARD = Path(__file__).resolve().parents[1] / "scenes" / "courtyard.usda"


def test_unshadowed_lights_come_first_and_the_header_counts_them():
    lights = renderer.load(COURTYARD).at(1.0).lights  # sun, two spots, lamp
    slots = [ShadowSlot(first_tile=0), ShadowSlot(), ShadowSlot(first_tile=1), ShadowSlot()]
    block = pack(zip(lights, slots), max_lights=8)
    count, unshadowed = np.frombuffer(block[:HEADER_BYTES], dtype=np.int32)[:2]
    assert (count, unshadowed) == (4, 2)
    records = np.frombuffer(block[HEADER_BYTES:], dtype=np.float32).reshape(8, FLOATS_PER_LIGHT)
    expected = [light_record(lights[i], slots[i]) for i in (1, 3, 0, 2)]  # order kept within each group
    np.testing.assert_array_equal(records[:4], np.asarray(expected, dtype=np.float32))
    assert not records[4:].any()
