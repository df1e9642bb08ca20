"""The light block's layout (no GL): the plan's shadowed lights first, in a fixed number of slots
(an inert record where one is off this frame), then the lights without a shadow map, so that the
main pass knows where each group starts at compile time (shaders/surface.frag). Records are made
from the frame's LightStates, with the emission they already resolved."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

import renderer
from renderer.blocks import LIGHT_BLOCK
from renderer.limits import MAX_LIGHTS
from renderer.gl.light_block import NO_SHADOW, ShadowSlot, inert_record, light_record, pack, slot_lights
from renderer.scene.frame import evaluate_light
from renderer.scene.radiometry import Emission

SCENES = Path(__file__).resolve().parents[1] / "scenes"
COURTYARD = SCENES / "courtyard.usda"


def courtyard_states():
    """The courtyard's sun, two spots and lamp at t = 1, each with a shadow state."""
    return [evaluate_light(i, light, {}, True, True, 1.0) for i, light in enumerate(renderer.load(COURTYARD).lights)]


def test_shadowed_lights_fill_their_slots_first_and_the_header_says_where_they_end():
    lights = courtyard_states()
    slots = [ShadowSlot(first_tile=0), ShadowSlot(), ShadowSlot(first_tile=1), ShadowSlot()]
    block = unpack(pack(slot_lights(zip(lights, slots), shadowed_slots=3, max_lights=8), max_lights=8), 8)
    assert tuple(block["light_count"]) == (5, 3, 0, 0)
    records = block["lights"]  # 8 and a zero one

    def expected(*indices: int) -> bytes:
        return b"".join(light_record(lights[i], slots[i]).tobytes() for i in indices)

    assert records[:2].tobytes() == expected(0, 2)  # order kept within each group
    assert records[2].tobytes() == inert_record().tobytes()
    assert records[2]["shadow_info"][1] == -1.0  # no shadow AOV channel
    assert not any(np.any(records[2][name]) for name in records.dtype.names if name != "shadow_info")
    assert records[3:5].tobytes() == expected(1, 3)
    assert not np.frombuffer(records[5:].tobytes(), np.uint8).any()


def test_a_record_takes_the_emission_its_state_resolved():
    state = replace(courtyard_states()[1], emission=Emission(np.array([1.5, 2.5, 3.5]), 0.0))
    record = light_record(state)
    assert tuple(record["color_diffuse"][:3]) == (1.5, 2.5, 3.5)
    assert record["cone"][3] == -1.0 and record["shadow_info"][1] == -1.0  # NO_SHADOW: no tile, no AOV


def test_domes_are_not_in_the_block():
    scene = renderer.load(SCENES / "spot_table.usda")  # a sphere light and a dome
    states = [evaluate_light(i, light, {}, True, None, 1.0) for i, light in enumerate(scene.lights)]
    block = unpack(pack(slot_lights([(s, NO_SHADOW) for s in states], max_lights=8), max_lights=8), 8)
    assert [s.kind for s in states] == ["sphere", "dome"]
    assert block["light_count"][0] == 1
    assert block["lights"][0].tobytes() == light_record(states[0]).tobytes()


def test_a_shadow_past_the_planned_slots_takes_one_more_slot():
    lights = courtyard_states()
    block = unpack(pack(slot_lights([(lights[0], ShadowSlot(first_tile=0)), (lights[1], NO_SHADOW)], shadowed_slots=0)))
    assert tuple(block["light_count"][:2]) == (2, 1)


def test_a_slot_with_a_compiled_filter_holds_only_a_light_drawn_with_it():
    """The first shadowed slots have the plan's filters compiled in (renderer/plan/variant.py,
    shadow_slot_filters): each takes the first light drawn with its filter, else an inert record,
    and the other shadowed lights follow it in order, past the compiled slots."""
    lights = courtyard_states()
    pcf, pcss = 1, 2
    slots = [ShadowSlot(first_tile=0, filter_code=pcss), ShadowSlot(first_tile=1, filter_code=pcf),
             ShadowSlot(first_tile=7, filter_code=pcss), ShadowSlot()]
    order = slot_lights(zip(lights, slots), shadowed_slots=3, slot_filters=(pcf, pcf))
    assert [light.path if light else None for light, _ in order] == \
        [lights[1].path, None, lights[0].path, lights[2].path, lights[3].path]
    block = unpack(pack(order))
    assert tuple(block["light_count"][:2]) == (5, 4)  # one inert slot more than planned
    assert block["lights"][1].tobytes() == inert_record().tobytes()


def unpack(block: bytes, max_lights: int = MAX_LIGHTS) -> np.ndarray:
    return np.frombuffer(block, LIGHT_BLOCK.dtype(MAX_LIGHTS=max_lights))[0]
