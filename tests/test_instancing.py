"""Instanced drawing of PointInstancer groups (renderer/gl/geometry.py's instance buffers, the
INSTANCED programs of shaders/surface.vert and shaders/depth.vert).

Each instancer's instances of one prototype gprim are one InstanceGroup: the main pass draws it
in one instanced call and each shadow tile in one more, and the picture is the one the same scene
gives drawn one call per instance (RenderSettings(instancing=False)), to float rounding."""
from __future__ import annotations

import numpy as np

import renderer
from renderer.frame_loop import Renderer, RenderSettings

from conftest import attr, box_mesh, camera, ground, light, material, mesh, prim, render, write_stage

SUN = light("DistantLight", "/Sun", np.array([[1, 0, 0, 0], [0, 0.5, 0.866, 0], [0, -0.866, 0.5, 0], [0, 0, 0, 1.0]]),
            intensity=3.0, angle=0.0)
VIEW = camera(eye=(0.0, 6.0, 6.0), target=(0.0, 0.0, 0.0))


def cubes(positions, *lines: str, cube_lines: tuple[str, ...] = (), path: str = "/Cubes", cube: str = "") -> str:
    """A PointInstancer of 0.2 m cubes (or the prototype prim ``cube``, named Cube) at ``positions``."""
    cube = cube or prim("Cube", "Cube", attr("double", "size", 0.2), *cube_lines)
    return prim("PointInstancer", path, f"rel prototypes = [<{path}/Protos/Cube>]",
                attr("int[]", "protoIndices", [0] * len(positions)),
                attr("point3f[]", "positions", [tuple(map(float, p)) for p in positions]), *lines,
                prim("Scope", "Protos", cube))


def grid(n: int, step: float = 0.3) -> list[tuple[float, float, float]]:
    """n x n positions on the ground's plane, 0.1 m up so no cube face lies in the ground's."""
    xz = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2) * step - (n - 1) * step / 2
    return [(x, 0.1, z) for x, z in xz]


def both(stage, gl_ctx, size: int = 96, t: float = 1.0):
    """(instanced image, its renderer, one-draw-per-instance image, its renderer)."""
    img, r = render(stage, gl_ctx, t=t, size=size)
    plain, p = render(stage, gl_ctx, t=t, size=size, instancing=False)
    return img, r, plain, p


def test_ten_thousand_cubes_are_one_instanced_call_and_cast_their_shadows(tmp_path, gl_ctx):
    """The 10,000 cubes of one PointInstancer: one instanced call in the main pass and one in each
    shadow tile, two draws in all per pass with the ground; the same pixels as 10,001 draws."""
    stage = write_stage(tmp_path, ground(), material(), VIEW, SUN, cubes(grid(100)))
    img, r, plain, p = both(stage, gl_ctx)
    assert len(r.scene.instances) == 10001 and [len(g.members) for g in r.scene.instance_groups] == [10000]
    tiles = r.frame_counters["shadow_passes"]
    assert tiles >= 1
    assert r.frame_counters["instanced_draws"] == 1 + tiles
    assert r.frame_counters["instances_drawn"] == 10000 * (1 + tiles)
    assert r.frame_counters["draw_calls"] == 2 * (1 + tiles)  # the ground and the cubes, in each pass
    assert p.frame_counters["instanced_draws"] == 0 and p.frame_counters["draw_calls"] == 10001 * (1 + tiles)
    np.testing.assert_allclose(img, plain, atol=2e-3)
    # its shadows are cast: the ground between the cubes is darker than with the prototype casting none
    (tmp_path / "free").mkdir()
    free_stage = write_stage(tmp_path / "free", ground(), material(), VIEW, SUN,
                             cubes(grid(100), cube_lines=(attr("bool", "primvars:luces:castShadows", False),)))
    free, f = render(free_stage, gl_ctx, size=96)
    assert f.frame_counters["instanced_draws"] == 1  # the main pass only: the group casts nothing
    # (the exact reference's shadows darken the mean by 8 %)
    assert float(img[..., 0].mean()) < 0.95 * float(free[..., 0].mean())


def test_hidden_and_mirrored_instances(tmp_path, gl_ctx):
    """invisibleIds leave the batch; a mirroring scale draws on its own (culling's winding is per
    call); the picture is the per-instance one."""
    positions = grid(4, step=0.6)
    scales = [(1.0, 1.0, 1.0)] * 16
    scales[5] = (-1.0, 1.0, 1.0)
    stage = write_stage(tmp_path, ground(), material(), VIEW, SUN,
                        cubes(positions, attr("int64[]", "invisibleIds", [2, 9]), attr("float3[]", "scales", scales)))
    img, r, plain, _ = both(stage, gl_ctx)
    tiles = r.frame_counters["shadow_passes"]
    assert r.frame_counters["instances_drawn"] == 13 * (1 + tiles)  # 16, less two hidden and one mirrored
    assert r.frame_counters["draw_calls"] == 3 * (1 + tiles)  # ground, the batch, the mirrored cube
    np.testing.assert_allclose(img, plain, atol=2e-3)


def test_instance_buffers_are_written_only_when_the_transforms_change(tmp_path, gl_ctx):
    """An instancer animated over frames 1..2 rewrites its buffer on each new frame; drawn again at
    the same time, and for a static instancer, nothing is uploaded past the per-frame blocks."""
    positions = grid(3, step=0.6)
    moved = [(x + 0.2, y, z) for x, y, z in positions]
    body = cubes(positions).replace("point3f[] positions = ", "point3f[] positions.timeSamples = { 1: ", 1)
    body = body.replace(f"{tuple(map(float, positions[-1]))}]\n", f"{tuple(map(float, positions[-1]))}], "
                        f"2: [{', '.join(str(tuple(map(float, p))) for p in moved)}] }}\n", 1)
    stage = write_stage(tmp_path, ground(), material(), VIEW, SUN, body, start=1.0, end=2.0)
    scene = renderer.load(stage)
    assert scene.instances[1].transform.is_animated  # [0]: the ground
    r = Renderer(scene, RenderSettings(width=64, height=64), ctx=gl_ctx, frames=[1.0, 2.0])
    uploads = []
    for t in (1.0, 2.0, 2.0):
        r.frame(t)
        uploads.append(r.frame_counters["bytes_uploaded"])
    matrices = 9 * 64
    assert uploads[0] - uploads[2] == matrices and uploads[1] - uploads[2] == matrices
    plain = Renderer(renderer.load(stage), RenderSettings(width=64, height=64, instancing=False), ctx=gl_ctx,
                     frames=[1.0, 2.0])
    np.testing.assert_allclose(r.frame(2.0), plain.frame(2.0), atol=2e-3)


def test_the_plan_says_whether_it_draws_instanced(tmp_path, gl_ctx):
    stage = write_stage(tmp_path, ground(), material(), VIEW, SUN, cubes(grid(2)))
    _, r = render(stage, gl_ctx)
    assert r.plan.variant.instanced and "INSTANCED" not in r.plan.variant.defines()
    _, off = render(stage, gl_ctx, instancing=False)
    assert not off.plan.variant.instanced and "instanced drawing: turned off" in off.plan.left_out


def test_a_prototype_with_vertex_colours_and_mixed_flags_draws_as_per_instance(tmp_path, gl_ctx):
    """A double-sided mesh prototype with per-vertex displayColor (the VERTEX_COLOR variant: the
    instanced vertex array carries the colours too), and a second instancer whose prototype casts
    no shadow: two groups, each one call per pass it is drawn in."""
    points, counts, indices = box_mesh((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1))
    colours = [(float(i & 1), float((i >> 1) & 1), float((i >> 2) & 1)) for i in range(8)]
    box = mesh("Cube", points, counts, indices, "uniform bool doubleSided = 1",
               'color3f[] primvars:displayColor = ' + str(colours) + ' (interpolation = "vertex")', material_path=None)
    free = cubes([(x, 0.1, 1.2) for x in (-0.6, 0.0, 0.6)], path="/Free",
                 cube_lines=(attr("bool", "primvars:luces:castShadows", False),))
    stage = write_stage(tmp_path, ground(), material(), VIEW, SUN, cubes(grid(4, step=0.6), cube=box), free)
    img, r, plain, _ = both(stage, gl_ctx)
    assert r.plan.variant.vertex_color and len(r.scene.instance_groups) == 2
    tiles = r.frame_counters["shadow_passes"]
    assert r.frame_counters["instanced_draws"] == 2 + tiles  # both groups in the main pass, one casts
    assert r.frame_counters["instances_drawn"] == 16 + 3 + 16 * tiles
    np.testing.assert_allclose(img, plain, atol=2e-3)
