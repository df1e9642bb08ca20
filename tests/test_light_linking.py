"""collection:lightLink (UsdLux LightAPI): which geometry a light lights, per instance.

Two spheres, a shadowed key light that excludes one of them and an unshadowed fill: each sphere
must match, to 1e-5, a render of the same stage with the key light and one without it, in the
rasterizer and in the exact reference; a script changes the link between frames.
"""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from conftest import attr, camera, light, material, prim, translate, write_stage, xform
from test_json_scene import FULL
from renderer.errors import RenderError
from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.json_scene import load_json
from renderer.io.usd import load_usd
from renderer.io.usd_write import write_usd
from renderer.reference import render as reference
from renderer.scene import collection_link, in_collection

SIZE = 64
RTOL = 1e-5


def stage(tmp_path, name: str, key: bool = True, fill: bool = True, link: str | None = None):
    """Spheres /A (x = -1.3) and /B (x = +1.3); a sphere light /Key (shadowed) and a distant /Fill."""
    balls = [prim("Sphere", path, xform(translate((x, 0.0, 0.0))), attr("double", "radius", 1.0),
                  "rel material:binding = </Mat>", meta='    prepend apiSchemas = ["MaterialBindingAPI"]')
             for path, x in (("/A", -1.3), ("/B", 1.3))]
    lights = []
    if key:
        lines = [link] if link else []
        meta = '    prepend apiSchemas = ["CollectionAPI:lightLink"]' if link else ""
        lights.append(light("SphereLight", "/Key", translate((0.5, 3.0, 4.0)), *lines, meta=meta, intensity=3000.0,
                            radius=0.05, treatAsPoint=True, shadow_enable=True))
    if fill:
        lights.append(light("DistantLight", "/Fill", None, intensity=0.7, angle=0.0))
    return write_stage(tmp_path, material(diffuse=(0.6, 0.5, 0.4), specular=(0.3, 0.3, 0.3)), *balls, *lights,
                       camera(eye=(0.0, 0.5, 7.0), target=(0.0, 0.0, 0.0), aperture=24.0), name=f"{name}.usda")


EXCLUDE_B = "rel collection:lightLink:excludes = </B>"


def halves(image: np.ndarray) -> dict[str, np.ndarray]:
    """Each sphere's pixels: the covered pixels of the left (/A) and right (/B) half."""
    covered = image[..., 3] > 0.5
    left = np.zeros_like(covered)
    left[:, : SIZE // 2] = True
    return {"/A": covered & left, "/B": covered & ~left}


def same(actual: np.ndarray, expected: np.ndarray, where: np.ndarray) -> None:
    assert where.sum() > 100
    assert expected[where][..., :3].max() > 0.01
    np.testing.assert_allclose(actual[where][..., :3], expected[where][..., :3], rtol=RTOL, atol=1e-7)


def frame(path, gl_ctx, t: float = 1.0) -> tuple[np.ndarray, Renderer]:
    renderer = Renderer(load_usd(path), RenderSettings(width=SIZE, height=SIZE), ctx=gl_ctx)
    return renderer.frame(t), renderer


def test_excluded_sphere_matches_the_render_without_the_light(tmp_path, gl_ctx):
    linked, renderer = frame(stage(tmp_path, "linked", link=EXCLUDE_B), gl_ctx)
    assert "LIGHT_LINKING" in renderer.plan.variant.defines()
    both, plain = frame(stage(tmp_path, "both"), gl_ctx)
    without, _ = frame(stage(tmp_path, "fill", key=False), gl_ctx)
    assert "LIGHT_LINKING" not in plain.plan.variant.defines()  # no link: today's shader exactly
    parts = halves(both)
    same(linked, both, parts["/A"])
    same(linked, without, parts["/B"])
    assert both[parts["/B"]][..., :3].mean() > 1.5 * without[parts["/B"]][..., :3].mean()  # the key matters


def test_includes_without_root(tmp_path, gl_ctx):
    link = "uniform bool collection:lightLink:includeRoot = 0\nrel collection:lightLink:includes = </A>"
    linked, _ = frame(stage(tmp_path, "linked", link=link), gl_ctx)
    both, _ = frame(stage(tmp_path, "both"), gl_ctx)
    without, _ = frame(stage(tmp_path, "fill", key=False), gl_ctx)
    parts = halves(both)
    same(linked, both, parts["/A"])
    same(linked, without, parts["/B"])


def test_reference_honours_linking(tmp_path):
    refs = {name: reference(load_usd(stage(tmp_path, name, **kw)), 1.0, SIZE, SIZE).beauty
            for name, kw in (("linked", {"link": EXCLUDE_B}), ("both", {}), ("fill", {"key": False}))}
    parts = halves(refs["both"])
    same(refs["linked"], refs["both"], parts["/A"])
    same(refs["linked"], refs["fill"], parts["/B"])


def test_rasterizer_matches_the_reference_when_linked(tmp_path, gl_ctx):
    path = stage(tmp_path, "linked", link=EXCLUDE_B)
    image, _ = frame(path, gl_ctx)
    ref = reference(load_usd(path), 1.0, SIZE, SIZE).beauty
    inside = (image[..., 3] > 0.5) & (ref[..., 3] > 0.5)
    # per-pixel shading against the exact one, edges aside (coverage differs by a pixel there)
    inner = inside & np.roll(inside, 1, 0) & np.roll(inside, -1, 0) & np.roll(inside, 1, 1) & np.roll(inside, -1, 1)
    err = np.abs(image[inner][..., :3] - ref[inner][..., :3]).mean() / ref[inner][..., :3].mean()
    assert err < 0.01


def test_a_script_changes_the_link_between_frames(tmp_path, gl_ctx):
    """The link is a plain Light value (USD collections are not time-sampled); update_light
    overrides it from the next frame, and the light-block slots carry it (the key is shadowed)."""
    both, _ = frame(stage(tmp_path, "both"), gl_ctx)
    without, _ = frame(stage(tmp_path, "fill", key=False), gl_ctx)
    parts = halves(both)
    renderer = Renderer(load_usd(stage(tmp_path, "linked", link=EXCLUDE_B)), RenderSettings(width=SIZE, height=SIZE),
                        ctx=gl_ctx, frames=[1.0, 2.0, 3.0])
    key = renderer.scene_light_ids[[lt.path for lt in renderer.scene.lights].index("/Key")]
    first = renderer.frame(1.0)
    renderer.registry.update_light(key, light_link=collection_link(excludes=["/A"]))
    second = renderer.frame(2.0)
    renderer.registry.clear_override(key, "light_link")
    renderer.registry.update_light(key, light_link=None)
    third = renderer.frame(3.0)
    same(first, without, parts["/B"])
    same(second, without, parts["/A"])
    same(second, both, parts["/B"])
    same(third, both, parts["/A"])
    same(third, both, parts["/B"])


def test_a_script_cannot_link_where_the_render_compiled_no_linking(tmp_path, gl_ctx):
    renderer = Renderer(load_usd(stage(tmp_path, "both")), RenderSettings(width=SIZE, height=SIZE), ctx=gl_ctx)
    with pytest.raises(RenderError, match="LIGHT_LINKING"):
        renderer.registry.update_light(renderer.scene_light_ids[0], light_link=collection_link(excludes=["/A"]))


def test_the_link_warning_is_gone_and_the_link_is_read(tmp_path):
    scene = load_usd(stage(tmp_path, "linked", link=EXCLUDE_B))
    assert not [w for w in scene.warnings if "lightLink" in w]
    key = next(lt for lt in scene.lights if lt.path == "/Key")
    assert key.light_link == ((), ("/B",), True)
    assert next(lt for lt in scene.lights if lt.path == "/Fill").light_link is None


@pytest.mark.parametrize("link, path, member", [
    (((), ("/B",), True), "/B/Mesh", False),  # below an exclude
    (((), ("/B",), True), "/Bee", True),  # a name that only starts like it
    ((("/W/B/C",), ("/W/B",), True), "/W/B/C/D", True),  # the nearest named ancestor wins
    ((("/W",), (), False), "/W/X", True),
    ((("/W",), (), False), "/V", False),
    ((("/",), ("/W",), False), "/V", True),
])
def test_collection_membership(link, path, member):
    assert in_collection(link, path) is member


def test_json_light_link(tmp_path):
    doc = copy.deepcopy(FULL)
    doc["lights"][1]["light_link"] = {"include_root": False, "includes": ["s"], "excludes": ["/World/Geometry/s/x"]}
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(doc))
    scene = load_json(path)[0]
    assert scene.lights[1].light_link == (("/World/Geometry/s",), ("/World/Geometry/s/x",), False)
    write_usd(scene, tmp_path / "converted.usda")  # luces convert keeps it
    back = next(lt for lt in load_usd(tmp_path / "converted.usda").lights if lt.path.endswith("/spot"))
    assert back.light_link == (("/World/Geometry/s",), ("/World/Geometry/s/x",), False)
