"""Contact shadows (``luces:shadow:contact``, issue 20): a screen-space march towards the light
through the casters' depth from the camera (renderer/gl/contact.py), against the exact reference."""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.reference import render as reference

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.shadow_quality import visibility_mismatch  # noqa: E402

ROOM = ROOT / "scenes" / "stress" / "camera_inside_room.usda"
COURTYARD = ROOT / "scenes" / "courtyard.usda"
SPOT_TABLE = ROOT / "scenes" / "spot_table.usda"


def with_contact(path: Path, length: float):
    """The scene with every light's contact length set."""
    scene = load_usd(path)
    for light in scene.lights:
        if light.kind != "dome":
            light.shadow = replace(light.shadow, contact=length)
    return scene


def render(scene, ctx, size: tuple[int, int]) -> tuple[Renderer, np.ndarray]:
    renderer = Renderer(scene, RenderSettings(width=size[0], height=size[1], aovs=("shadow",)), ctx=ctx,
                        frames=[1.0])
    try:
        return renderer, renderer.frame(1.0)
    finally:
        renderer.release()


def test_contact_shadows_leave_the_inside_of_a_closed_box_exactly_dark(gl_ctx):
    """camera_inside_room: the sun's map lets light in along the sun-side inside edges (its
    texels straddle the walls' silhouette); a 0.5 m march towards the sun meets the wall. With
    the plan's choice of maps (the default) the inside is exactly dark with the march, and
    without it the band is there: 5 pixels of 4096 lit at 64x64 (17 with one 1024 map; measured)."""
    ref = reference(load_usd(ROOM), 1.0, 64, 64)
    assert np.all(ref.beauty[..., :3] == 0.0)
    off, image_off = render(with_contact(ROOM, 0.0), gl_ctx, (64, 64))
    on, image_on = render(with_contact(ROOM, 0.5), gl_ctx, (64, 64))
    assert "SHADOW_CONTACT" not in off.plan.defines and "SHADOW_CONTACT" in on.plan.defines
    band = int(np.sum(image_off[..., :3].max(axis=-1) > 0.0))
    assert 0 < band <= 16, f"without contact shadows {band} pixels lit"  # the band, as measured
    assert np.all(image_on[..., :3] == 0.0), f"{int((image_on[..., :3].max(-1) > 0).sum())} pixels lit"


@pytest.mark.parametrize("path, size", [(COURTYARD, (128, 72)), (SPOT_TABLE, (256, 144))], ids=["demo", "spot_table"])
def test_contact_shadows_do_not_shadow_what_the_reference_lights(gl_ctx, path, size):
    """A 0.3 m march on every light: no light's AOV disagrees with the reference on more pixels
    than without, and none is darkened where the reference is lit. On spot_table a march as thick
    as it is long darkened the table beside the ball and the post (CONTACT_THICKNESS)."""
    scene = with_contact(path, 0.3)
    ref = reference(scene, 1.0, *size)
    renderers = {length: render(with_contact(path, length), gl_ctx, size) for length in (0.0, 0.3)}
    for i, s in enumerate(renderers[0.0][0].plan.shadowed):
        truth = ref.visibility[s.path]
        off, on = (renderers[length][1][..., 4 + i] for length in (0.0, 0.3))
        before, after = visibility_mismatch(off, truth), visibility_mismatch(on, truth)
        assert after.bad <= before.bad, (s.path, before, after)
        lit = np.isfinite(truth) & (truth == 1.0)
        assert np.sum(lit & (on < 0.5)) <= np.sum(lit & (off < 0.5)), s.path
