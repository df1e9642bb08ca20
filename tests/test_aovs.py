"""Geometry AOVs: Z is the camera depth along the view axis, N the world-space shading normal;
both only exist when asked for."""
from __future__ import annotations

import numpy as np

from renderer.io.exr import read_exr
from renderer.io.usd import load_usd
from renderer.frame_loop import Renderer, RenderSettings, render_sequence

STAGE = """#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Mesh "Ground" {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-50, 0, 50), (50, 0, 50), (50, 0, -50), (-50, 0, -50)]
}
def DistantLight "Sun" {
    float inputs:angle = 0
    bool inputs:shadow:enable = 0
    float xformOp:rotateX = -90
    uniform token[] xformOpOrder = ["xformOp:rotateX"]
}
def Camera "Cam" {
    float focalLength = 20
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 3, 0)
    float xformOp:rotateX = -90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}
"""


def test_z_and_n_channels_hold_depth_and_normal(tmp_path, gl_ctx):
    path = tmp_path / "ground.usda"
    path.write_text(STAGE)
    scene = load_usd(path)
    out = tmp_path / "out" / "g.####.exr"
    render_sequence(scene, [1.0], str(out), RenderSettings(32, 32, half=False, aovs=("Z", "N")),
                    show_progress=False, ctx=gl_ctx)
    pixels, spec = read_exr(tmp_path / "out" / "g.0001.exr")
    names = list(spec.channelnames)
    assert {"Z", "N.X", "N.Y", "N.Z"} <= set(names)
    # a camera 3 m above the ground looking straight down: depth 3 everywhere, normal +Y
    np.testing.assert_allclose(pixels[..., names.index("Z")], 3.0, rtol=1e-5)
    np.testing.assert_allclose(pixels[..., names.index("N.Y")], 1.0, atol=1e-6)
    np.testing.assert_allclose(pixels[..., names.index("N.X")], 0.0, atol=1e-6)


def test_geometry_aovs_are_left_out_unless_asked(tmp_path, gl_ctx):
    path = tmp_path / "ground.usda"
    path.write_text(STAGE)
    r = Renderer(load_usd(path), RenderSettings(16, 16), gl_ctx)
    assert "GEOMETRY_AOV_LOCATION" not in r.plan.defines and len(r.color_targets) == 1
    assert r.channel_names() == ["R", "G", "B", "A"] and r.frame(1.0).shape == (16, 16, 4)
