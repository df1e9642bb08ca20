"""MeshLightAPI geometry emits (docs/radiometry.md, "Mesh lights"): drawn, showing its radiance,
and lighting the scene as rect emitters over its flat patches, rendered for real on EGL.

A rectangular card is exact (it is one rect); a sphere's 2048 facets merge into 8 rects with a
warning, and the floor under it is compared with the sphere's exact form factor.
"""
from __future__ import annotations

import math

import numpy as np

from conftest import (attr, camera, ground, light, material, pixel_rays, plane_points, prim, render, translate,
                      write_stage, xform)
from renderer.io.usd import load_usd
from renderer.limits import MAX_MESH_LIGHT_EMITTERS
from test_area_lights import frame, rgb, sphere_form_factor

RHO = 0.5
COLOR = (1.0, 0.5, 0.25)


def emitting(type_name: str, path: str, *lines: str, intensity: float = 3.0, normalize: bool = False) -> str:
    """A gprim with MeshLightAPI bound to /Mat."""
    return prim(type_name, path, *lines, attr("float", "inputs:intensity", intensity),
                attr("color3f", "inputs:color", COLOR), attr("bool", "inputs:normalize", normalize),
                "rel material:binding = </Mat>", meta='    prepend apiSchemas = ["MaterialBindingAPI", "MeshLightAPI"]')


def card(path: str = "/Card", width: float = 2.0, height: float = 1.0, centre=(0.2, 1.0, 0.1), **kw) -> str:
    """A width x height card in the XZ plane at ``centre``, facing down (its only face)."""
    w, h = width / 2.0, height / 2.0
    points = [(-w, 0.0, -h), (w, 0.0, -h), (w, 0.0, h), (-w, 0.0, h)]
    return emitting("Mesh", path, attr("point3f[]", "points", points), attr("int[]", "faceVertexCounts", [4]),
                    attr("int[]", "faceVertexIndices", [0, 1, 2, 3]), 'uniform token subdivisionScheme = "none"',
                    xform(translate(centre)), **kw)


def stage(folder, *prims: str, name: str = "scene.usda"):
    return write_stage(folder, ground(), material(diffuse=(RHO,) * 3),
                       camera(eye=(0.0, 5.0, 4.0), target=(0.0, 0.0, 0.0)), *prims, name=name)


def test_a_card_emits_as_the_rect_light_of_its_size_and_pose(tmp_path, gl_ctx):
    """The floor under a 2 x 1 MeshLightAPI card is the floor under a 2 x 1 RectLight in its place
    (the card is drawn but single-sided: seen from above, its back is culled)."""
    meshed, _ = render(stage(tmp_path, card(), name="card.usda"), gl_ctx, size=96)
    rect = light("RectLight", "/Rect", frame((0.2, 1.0, 0.1), (0.0, -1.0, 0.0)), intensity=3.0, color=COLOR,
                 width=2.0, height=1.0)
    plain, r = render(stage(tmp_path, rect, name="rect.usda"), gl_ctx, size=96)
    assert rgb(plain).max() > 0.0
    assert np.allclose(rgb(meshed), rgb(plain), rtol=1e-4, atol=1e-6 * rgb(plain).max())
    scene = load_usd(tmp_path / "card.usda")
    assert [(light.path, light.kind) for light in scene.lights] == [("/Card", "rect")]
    assert not [w for w in scene.warnings if "MeshLightAPI" in w]


def test_a_sphere_merges_into_rects_with_a_warning_and_lights_like_a_sphere(tmp_path, gl_ctx):
    """A MeshLightAPI Sphere: its facets merge into the emitter limit (one warning), its own pixels
    show its radiance L exactly (it neither lights nor shadows itself), and the floor under it is
    within the stated bound of the exact sphere form factor (the 8 rects sit inside the sphere
    and face outwards: measured 3.3% mean, 14.5% worst pixel where the floor is lit above 5% of
    its peak)."""
    centre, radius = (0.0, 0.8, 0.0), 0.3
    ball = emitting("Sphere", "/Ball", attr("double", "radius", radius), xform(translate(centre)))
    path = stage(tmp_path, ball)
    scene = load_usd(path)
    assert [light.path for light in scene.lights] == [f"/Ball:emitter{k}" for k in range(MAX_MESH_LIGHT_EMITTERS)]
    merged = [w for w in scene.warnings if "MeshLightAPI" in w]
    assert len(merged) == 1 and "merged into 8 rect emitters" in merged[0] and merged[0].startswith("/Ball:")
    img, r = render(path, gl_ctx, size=96)
    origin, direction = pixel_rays(r)
    to_centre = np.asarray(centre) - origin
    miss = np.linalg.norm(to_centre - np.sum(to_centre * direction, axis=-1, keepdims=True) * direction, axis=-1)
    on_ball, near_ball = miss < radius * 0.98, miss < radius * 1.02  # clear of the silhouette's pixels
    assert on_ball.sum() > 30
    assert np.allclose(rgb(img)[on_ball], 3.0 * np.array(COLOR), rtol=1e-5)
    points = plane_points(r)
    floor = ~near_ball & np.isfinite(points[..., 0])
    expected = RHO / math.pi * 3.0 * sphere_form_factor(points, centre, radius)[..., None] * np.array(COLOR)
    lit = floor & (expected[..., 0] > 0.05 * expected[..., 0].max())
    error = np.abs(rgb(img) - expected)[lit] / expected[lit]
    assert lit.sum() > 500 and error.mean() < 0.05 and error.max() < 0.2, (error.mean(), error.max())


def test_normalize_spreads_the_power_over_the_whole_mesh(tmp_path):
    """With normalize on, every emitter has the mesh's radiance J / total area: a two-card mesh's
    emitters share J by area, and the surface shows that one radiance."""
    lines = [attr("point3f[]", "points", [(-1, 1, -0.5), (0, 1, -0.5), (0, 1, 0.5), (-1, 1, 0.5),
                                          (0.5, 1.5, -0.5), (1.5, 1.5, -0.5), (1.5, 1.5, 1.5), (0.5, 1.5, 1.5)]),
             attr("int[]", "faceVertexCounts", [4, 4]), attr("int[]", "faceVertexIndices", [0, 1, 2, 3, 4, 5, 6, 7]),
             'uniform token subdivisionScheme = "none"']
    scene = load_usd(stage(tmp_path, emitting("Mesh", "/Pair", *lines, intensity=6.0, normalize=True)))
    small, large = sorted(scene.lights, key=lambda light: float(light.width.at(1.0) * light.height.at(1.0)))
    assert math.isclose(float(small.width.at(1.0) * small.height.at(1.0)), 1.0, rel_tol=1e-9)
    assert math.isclose(float(large.width.at(1.0) * large.height.at(1.0)), 2.0, rel_tol=1e-9)
    assert math.isclose(float(small.intensity.at(1.0)), 2.0, rel_tol=1e-9)  # 6 * 1 / 3
    assert math.isclose(float(large.intensity.at(1.0)), 4.0, rel_tol=1e-9)  # 6 * 2 / 3
    assert small.normalize and large.normalize


def test_switching_the_light_off_darkens_its_surface_too(tmp_path, gl_ctx):
    """The surface's radiance is its emitters' as the registry holds them this frame: a script that
    turns every emitter of a MeshLightAPI sphere down to 0 leaves the whole frame black."""
    ball = emitting("Sphere", "/Ball", attr("double", "radius", 0.3), xform(translate((0.0, 0.8, 0.0))))
    img, renderer = render(stage(tmp_path, ball), gl_ctx, size=64)
    for key in renderer.scene_light_ids:
        renderer.registry.update_light(key, intensity=0.0)
    dark = renderer.frame(1.0)
    assert rgb(img).max() > 1.0 and rgb(dark).max() == 0.0


def test_validate_says_what_render_will_do_with_a_mesh_light(tmp_path, capsys):
    """luces validate names the emitters the sphere becomes and the merge, as the render does."""
    from renderer.cli import main

    ball = emitting("Sphere", "/Ball", attr("double", "radius", 0.3), xform(translate((0.0, 0.8, 0.0))))
    assert main(["validate", str(stage(tmp_path, ball))]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "lights: 8 rect" in out
    assert "warning: /Ball: MeshLightAPI emission of 2048 flat facets is merged into 8 rect emitters" in out
