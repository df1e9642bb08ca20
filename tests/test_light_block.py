"""The light block's layout (no GL): the plan's shadowed lights first, in a fixed number of slots
(an inert record where one is off this frame), then the lights without a shadow map, so that the
main pass knows where each group starts at compile time (shaders/surface.frag)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import renderer
from renderer.gl.light_block import FLOATS_PER_LIGHT, HEADER_BYTES, ShadowSlot, inert_record, light_record, pack

COURTYARD = Path(__file__).resolve().parents[1] / "scenes" / "courtyard.usda"


def test_shadowed_lights_fill_their_slots_first_and_the_header_says_where_they_end():
    lights = renderer.load(COURTYARD).at(1.0).lights  # sun, two spots, lamp
    slots = [ShadowSlot(first_tile=0), ShadowSlot(), ShadowSlot(first_tile=1), ShadowSlot()]
    block = pack(zip(lights, slots), shadowed_slots=3, max_lights=8)
    end, shadowed_slots = np.frombuffer(block[:HEADER_BYTES], dtype=np.int32)[:2]
    assert (end, shadowed_slots) == (5, 3)
    records = np.frombuffer(block[HEADER_BYTES:], dtype=np.float32).reshape(9, FLOATS_PER_LIGHT)  # 8 and a zero one
    expected = [light_record(lights[i], slots[i]) for i in (0, 2)]  # order kept within each group
    np.testing.assert_array_equal(records[:2], np.asarray(expected, dtype=np.float32))
    np.testing.assert_array_equal(records[2], inert_record().astype(np.float32))
    assert not records[2, :21].any() and records[2, 21] == -1.0  # no emission, no shadow AOV channel
    expected = [light_record(lights[i], slots[i]) for i in (1, 3)]
    np.testing.assert_array_equal(records[3:5], np.asarray(expected, dtype=np.float32))
    assert not records[5:].any()


def test_more_shadowed_lights_than_slots_is_refused():
    lights = renderer.load(COURTYARD).at(1.0).lights
    with pytest.raises(ValueError, match="shadowed slots"):
        pack([(lights[0], ShadowSlot(first_tile=0))], shadowed_slots=0)
