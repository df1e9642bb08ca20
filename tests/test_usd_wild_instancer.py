"""USD from the wild: UsdGeom.PointInstancer. Prototypes, protoIndices, positions, half-float
orientations, scales, invisibleIds and inactiveIds, nested instancers and velocities, each
checked against where UsdGeom.PointInstancer.ComputeInstanceTransformsAtTime puts the instances,
and a 10,000-cube instancer that renders and casts shadows.

Each instance becomes one scene instance of the prototype's mesh, which is uploaded once (the
instances share it); the instances of one prototype are drawn in one instanced call
(tests/test_instancing.py)."""
from __future__ import annotations

import numpy as np
import pytest

import renderer
from renderer.errors import SceneError

from conftest import attr, camera, ground, light, material, prim, render, write_stage

DOME = light("DomeLight", "/Dome", None, intensity=1.0)


def instancer(path: str, positions, indices, *lines: str, prototypes=("Cube",), inner: str = "") -> str:
    """A PointInstancer with unit cube prototypes (or ``inner`` prototype prims) under it."""
    protos = inner or "".join(prim("Cube", name, attr("double", "size", 1.0)) for name in prototypes)
    targets = ", ".join(f"<{path}/Protos/{name}>" for name in prototypes)
    return prim("PointInstancer", path, f"rel prototypes = [{targets}]", attr("int[]", "protoIndices", indices),
                attr("point3f[]", "positions", [tuple(map(float, p)) for p in positions]), *lines,
                prim("Scope", "Protos", protos))


def centres(scene) -> np.ndarray:
    return np.array([inst.transform.at(1.0)[:3, 3] for inst in scene.instances])


def test_positions_orientations_scales_and_hidden_ids(tmp_path):
    """A half quaternion turns instance 1 by 90 degrees about Y; instance 2 is scaled by 2;
    instance 3 is in invisibleIds and is hidden; instance 4 is inactive and hidden."""
    half = np.sqrt(0.5)
    lines = (attr("quath[]", "orientations", [(1.0, 0.0, 0.0, 0.0), (half, 0.0, half, 0.0)] + [(1.0, 0.0, 0.0, 0.0)] * 3),
             attr("float3[]", "scales", [(1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (2.0, 2.0, 2.0), (1.0, 1.0, 1.0),
                                         (1.0, 1.0, 1.0)]),
             attr("int64[]", "invisibleIds", [3]))
    body = instancer("/Inst", [(i * 3.0, 0.0, 0.0) for i in range(5)], [0] * 5, *lines).replace(
        'def PointInstancer "Inst"', 'def PointInstancer "Inst" (\n    inactiveIds = [4]\n)')
    scene = renderer.load(write_stage(tmp_path, body, DOME, camera()))
    assert len(scene.meshes) == 1 and len(scene.instances) == 5
    np.testing.assert_allclose(centres(scene), [(i * 3.0, 0.0, 0.0) for i in range(5)], atol=1e-6)
    m1 = scene.instances[1].transform.at(1.0)[:3, :3]
    np.testing.assert_allclose(m1 @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], atol=2e-3)  # half floats: 1e-3
    np.testing.assert_allclose(np.linalg.det(scene.instances[2].transform.at(1.0)[:3, :3]), 8.0, rtol=1e-6)
    assert [bool(i.visible.at(1.0)) for i in scene.instances] == [True, True, True, False, False]


def test_a_nested_instancer_places_each_inner_instance_in_each_outer_one(tmp_path, gl_ctx):
    inner = instancer("/Outer/Protos/Row", [(0.0, 0.0, 0.0), (0.0, 2.0, 0.0)], [0, 0])
    body = instancer("/Outer", [(-3.0, 0.0, 0.0), (0.0, 0.0, 0.0), (3.0, 0.0, 0.0)], [0, 0, 0], prototypes=("Row",),
                     inner=inner.replace('def PointInstancer "Outer/Protos/Row"', 'def PointInstancer "Row"'))
    stage = write_stage(tmp_path, body, DOME, camera(eye=(0.0, 1.0, 12.0), target=(0.0, 1.0, 0.0)))
    scene = renderer.load(stage)
    got = sorted(map(tuple, np.round(centres(scene), 6)))
    assert got == sorted((x, y, 0.0) for x in (-3.0, 0.0, 3.0) for y in (0.0, 2.0))
    img, _ = render(stage, gl_ctx)
    assert (img[..., 0] > 0.1).sum() > 6 * 9  # six cubes drawn, each several pixels


def test_velocities_extrapolate_between_samples_as_usd_does(tmp_path):
    """positions authored at frame 1 with velocities of 24 units/s at 24 fps: frame 3 is 2 units on."""
    body = instancer("/Inst", [(0.0, 0.0, 0.0)], [0], attr("vector3f[]", "velocities", [(24.0, 0.0, 0.0)]))
    body = body.replace("point3f[] positions = ", "point3f[] positions.timeSamples = { 1: ").replace(
        "vector3f[] velocities = ", "vector3f[] velocities.timeSamples = { 1: ")
    body = body.replace("(0.0, 0.0, 0.0)]\n", "(0.0, 0.0, 0.0)] }\n").replace("(24.0, 0.0, 0.0)]\n",
                                                                            "(24.0, 0.0, 0.0)] }\n")
    scene = renderer.load(write_stage(tmp_path, body, DOME, camera(), start=1.0, end=3.0))
    np.testing.assert_allclose(scene.instances[0].transform.at(3.0)[:3, 3], (2.0, 0.0, 0.0), atol=1e-5)
    np.testing.assert_allclose(scene.instances[0].transform.at(2.0)[:3, 3], (1.0, 0.0, 0.0), atol=1e-5)


def test_proto_indices_out_of_range_are_a_located_error(tmp_path):
    with pytest.raises(SceneError) as err:
        renderer.load(write_stage(tmp_path, instancer("/Inst", [(0, 0, 0), (1, 0, 0)], [0, 2]), DOME, camera()))
    assert err.value.where == "/Inst"
    assert "protoIndices: index 2 is outside the 1 prototypes" in str(err.value)


def test_ten_thousand_instanced_cubes_render_and_cast_shadows(tmp_path, gl_ctx):
    """100 x 100 cubes of 0.2 m on a 0.3 m grid under a slanted sun: the ground between them is
    shadowed where the sun is blocked, and is not when the prototype casts no shadows."""
    grid = np.stack(np.meshgrid(np.arange(100), np.arange(100)), -1).reshape(-1, 2) * 0.3 - 15.0
    positions = [(x, 0.1, z) for x, z in grid]
    sun = light("DistantLight", "/Sun", np.array([[1, 0, 0, 0], [0, 0.5, 0.866, 0], [0, -0.866, 0.5, 0], [0, 0, 0, 1.0]]),
                intensity=3.0, angle=0.0)
    view = camera(eye=(0.0, 6.0, 6.0), target=(0.0, 0.0, 0.0))

    def scene(folder, *cube_lines):
        (tmp_path / folder).mkdir()
        cube = prim("Cube", "Cube", attr("double", "size", 0.2), *cube_lines)
        return write_stage(tmp_path / folder, ground(), material(), view, sun,
                           instancer("/Cubes", positions, [0] * len(positions), inner=cube))

    img, r = render(scene("cast"), gl_ctx)
    assert len(r.scene.instances) == 10001 and len(r.scene.meshes) == 2  # the cube mesh is uploaded once
    assert r.counters.shadow_passes >= 1
    free, _ = render(scene("free", attr("bool", "primvars:luces:castShadows", False)), gl_ctx)
    # (the exact reference's shadows darken the mean by 4.5 %)
    assert float(img[..., 0].mean()) < 0.98 * float(free[..., 0].mean())
