"""Shadowed SH (per-vertex transfer): concave objects darken inside, and agree with ray-traced
ambient occlusion of a constant environment, where order-2 transfer is exact up to sampling."""
from __future__ import annotations

import math

import numpy as np
import pytest

import renderer
from renderer.reference.raycast import RayScene, sphere_directions
from renderer.frame_loop import Renderer, RenderSettings
from renderer.lighting.sh_transfer import _inset, compute_transfer

CUP = """#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
    startTimeCode = 1
    endTimeCode = 5
)
def Mesh "Cup" {
    int[] faceVertexCounts = [4, 4, 4, 4, 4]
    int[] faceVertexIndices = [0, 1, 5, 4,  1, 2, 6, 5,  2, 3, 7, 6,  3, 0, 4, 7,  0, 3, 2, 1]
    point3f[] points = [(-1, 0, 1), (1, 0, 1), (1, 0, -1), (-1, 0, -1), (-1, 2, 1), (1, 2, 1), (1, 2, -1), (-1, 2, -1)]
    uniform bool doubleSided = 1
    uniform token subdivisionScheme = "none"
    %(xform)s
}
def DomeLight "Env" {
    float inputs:intensity = %(intensity)s
    bool luces:sh:shadowed = %(shadowed)s
}
def Camera "Cam" {
    float focalLength = 30
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 6, 5)
    float xformOp:rotateX = -45
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}
"""


def _cup(tmp_path, shadowed=1, intensity=2.0, xform=""):
    path = tmp_path / f"cup{shadowed}{len(xform)}.usda"
    path.write_text(CUP % {"shadowed": shadowed, "intensity": intensity, "xform": xform})
    return renderer.load(path)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LUCES_CACHE_DIR", str(tmp_path / "cache"))


def test_transfer_matches_ray_traced_occlusion_of_a_constant_dome(tmp_path):
    scene = _cup(tmp_path)
    transfer = compute_transfer(scene).per_instance[0]
    L = scene.lights[0].dome.radiance_sh  # unit constant dome
    mesh = scene.meshes[0]
    points = _inset(mesh.points, mesh.triangles)
    dirs, weights = sphere_directions(16384)
    rays = RayScene(scene, scene.start)
    for side, normals, column in (("front", mesh.normals, slice(0, 9)), ("back", -mesh.normals, slice(9, 18))):
        reference = rays.hemisphere_integral(points, normals, dirs, weights)[:, 0]  # integral of V cos
        ours = (transfer[:, column] @ L)[:, 0]
        err = np.abs(ours - reference) / math.pi
        print(f"{side}: max |E - E_ref| / pi = {err.max():.4f}, mean {err.mean():.4f}")
        assert err.max() < 0.02, side  # 1024 vs 16384 directions: sampling error only
    # the inside of the cup is the concave side: well below the open-sky pi
    assert np.all((transfer[:, 9:] @ L)[:, 0] < 0.5 * math.pi)


def test_inside_of_a_concave_object_renders_darker_than_unshadowed(tmp_path, gl_ctx):
    shadowed = Renderer(_cup(tmp_path, 1), RenderSettings(96, 96), gl_ctx).frame(1.0)
    plain = Renderer(_cup(tmp_path, 0), RenderSettings(96, 96), gl_ctx).frame(1.0)
    covered = plain[..., 3] > 0
    # unshadowed: every pixel is albedo * L = 0.18 * 2 (white furnace of a constant dome)
    assert np.allclose(plain[covered][:, :3], 0.36, rtol=1e-4)
    # the cup's floor and inner walls, seen through its opening, fall well below the open sky
    darkest = shadowed[covered][:, :3].max(axis=1)
    assert darkest.min() < 0.25 * 0.36
    assert np.mean(darkest < 0.8 * 0.36) > 0.2
    assert np.all(np.isfinite(shadowed))
    assert shadowed[covered][:, :3].max() <= 0.36 * 1.001  # occlusion only removes light


def test_transfer_is_cached_and_animated_geometry_is_left_out(tmp_path, gl_ctx):
    first = compute_transfer(_cup(tmp_path))
    second = compute_transfer(_cup(tmp_path))
    assert (first.computed, first.cache_hits) == (1, 0)
    assert (second.computed, second.cache_hits) == (0, 1)
    np.testing.assert_array_equal(first.per_instance[0], second.per_instance[0])
    moving = _cup(tmp_path, xform='double3 xformOp:translate.timeSamples = {1: (0, 0, 0), 5: (1, 0, 0)}\n'
                                  '    uniform token[] xformOpOrder = ["xformOp:translate"]')
    result = compute_transfer(moving)
    assert result.per_instance == {}
    assert any("/Cup: animated" in note for note in result.left_out)
    r = Renderer(moving, RenderSettings(64, 64), gl_ctx, frames=[1.0])
    assert any("/Cup: animated" in note for note in r.plan.left_out)
    assert np.all(np.isfinite(r.frame(1.0)))
