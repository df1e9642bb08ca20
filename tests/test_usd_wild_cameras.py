"""USD from the wild: orthographic cameras, aperture offsets, the framing camera of a stage without
one over the whole frame range, and ``luces validate`` agreeing with ``luces render``; each
rendered for real from a stage written as text, lit by a constant DomeLight of radiance 1 (a
surface of diffuse colour k_d shows k_d)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np

import renderer
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene.camera import look_at

from conftest import attr, light, mesh, prim, render, translate, write_stage, xform

DOME = light("DomeLight", "/Dome", None, intensity=1.0)


def strip(squares: int = 8) -> str:
    """Unit squares along -Z on the floor, alternately white and black (uniform displayColor)."""
    top = squares / 2
    points = [(x, 0.0, top - k) for k in range(squares + 1) for x in (-0.5, 0.5)]
    indices = [i for k in range(squares) for i in (2 * k, 2 * k + 1, 2 * k + 3, 2 * k + 2)]
    colours = [(1.0, 1.0, 1.0) if k % 2 == 0 else (0.0, 0.0, 0.0) for k in range(squares)]
    colour = attr("color3f[]", "primvars:displayColor", colours) + ' (\n    interpolation = "uniform"\n)'
    return mesh("/Strip", points, [4] * squares, indices, colour, material_path=None)


def cam(*lines: str, eye=(0.0, 4.0, 4.0), target=(0.0, 0.0, 0.0)) -> str:
    return prim("Camera", "/Cam", xform(look_at(eye, target)), attr("float2", "clippingRange", (0.01, 100.0)), *lines)


def edges(column: np.ndarray) -> np.ndarray:
    """Rows (sub-pixel) where the red channel crosses 0.5 down ``column``."""
    v = column - 0.5
    rows = np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]
    return rows + v[rows] / (v[rows] - v[rows + 1])


def test_an_orthographic_camera_images_a_unit_grid_with_equal_spacing(tmp_path, gl_ctx):
    ortho = cam('token projection = "orthographic"', attr("float", "horizontalAperture", 100.0),
                attr("float", "verticalAperture", 100.0))  # 10 m wide: tenths of a stage unit
    img, r = render(write_stage(tmp_path, strip(), ortho, DOME), gl_ctx, size=128)
    found = edges(img[:, 64, 0])
    assert len(found) == 8, found  # the near end of the first (white) square, then seven between squares
    spacing = np.diff(found)
    # the floor at 45 degrees: a unit square is cos 45 metres tall in a 10 m window of 128 pixels
    np.testing.assert_allclose(spacing, 128 / 10 * np.sqrt(0.5), atol=1.0)
    assert spacing.max() - spacing.min() <= 1.0
    (tmp_path / "p").mkdir()
    perspective = cam(attr("float", "focalLength", 10.0), attr("float", "horizontalAperture", 20.0),
                      attr("float", "verticalAperture", 20.0))
    img, _ = render(write_stage(tmp_path / "p", strip(), perspective, DOME), gl_ctx, size=128)
    spacing = np.diff(edges(img[:, 64, 0]))
    assert spacing.max() / spacing.min() > 1.5  # perspective foreshortens: the check can tell them apart


def test_aperture_offsets_shift_the_image_by_the_expected_pixels(tmp_path, gl_ctx):
    """A window shifted by half its aperture moves the picture by half the image: an offset of
    5 mm in a 20 mm aperture moves it 16 of 64 pixels left; 2.5 mm up moves it 8 pixels down."""
    square = mesh("/Square", [(-0.5, -0.5, 0.0), (0.5, -0.5, 0.0), (0.5, 0.5, 0.0), (-0.5, 0.5, 0.0)], [4],
                  [0, 1, 2, 3], attr("color3f[]", "primvars:displayColor", [(1.0, 1.0, 1.0)]), material_path=None)
    lens = (attr("float", "focalLength", 20.0), attr("float", "horizontalAperture", 20.0),
            attr("float", "verticalAperture", 20.0))

    def centroid(*lines: str, folder: str) -> np.ndarray:
        (tmp_path / folder).mkdir()
        img, _ = render(write_stage(tmp_path / folder, square, cam(*lens, *lines, eye=(0.0, 0.0, 5.0)), DOME), gl_ctx)
        rows, cols = np.nonzero(img[..., 0] > 0.5)
        return np.array([rows.mean(), cols.mean()])

    centred = centroid(folder="a")
    np.testing.assert_allclose(centred, (31.5, 31.5), atol=0.3)
    shifted = centroid(attr("float", "horizontalApertureOffset", 5.0), attr("float", "verticalApertureOffset", 2.5),
                       folder="b")
    np.testing.assert_allclose(shifted - centred, (8.0, -16.0), atol=0.3)


def test_the_framing_camera_sees_animated_content_on_every_frame(tmp_path, gl_ctx):
    moving = prim("Cube", "/Box", xform({1.0: translate((-10.0, 0.0, 0.0)), 10.0: translate((10.0, 0.0, 0.0))}),
                  attr("color3f[]", "primvars:displayColor", [(1.0, 1.0, 1.0)]))
    scene = renderer.load(write_stage(tmp_path, moving, DOME, start=1.0, end=10.0))
    assert scene.cameras[0].framing
    r = Renderer(scene, RenderSettings(width=64, height=36), ctx=gl_ctx, frames=[1.0, 10.0])
    for t in (1.0, 10.0):
        img = r.frame(t)
        lit = np.nonzero(img[..., 0] > 0.5)
        assert len(lit[0]) > 4, f"the box leaves the view at frame {t:g}"
        assert lit[1].min() > 0 and lit[1].max() < 63, f"the box touches the frame's edge at {t:g}"


def test_validate_names_the_framing_camera_and_refuses_what_render_refuses(tmp_path):
    box = prim("Cube", "/Box")
    path = write_stage(tmp_path, box, DOME)
    out = subprocess.run([sys.executable, "-m", "renderer.cli", "validate", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "no camera (a framing camera is made)" in out.stdout and "1 cameras" not in out.stdout
    assert "the stage has no camera" in out.stdout
    backwards = write_stage(tmp_path, box, DOME, name="backwards.usda", start=5.0, end=2.0)
    out = subprocess.run([sys.executable, "-m", "renderer.cli", "validate", str(backwards)], capture_output=True,
                         text=True)
    rendered = subprocess.run([sys.executable, "-m", "renderer.cli", "render", str(backwards), "-o",
                               str(tmp_path / "out" / "f.####.exr"), "--width", "16", "--height", "16"],
                              capture_output=True, text=True)
    assert out.returncode == 1 and rendered.returncode != 0
    message = "the scene's time range 5..2 holds no frames"
    assert message in out.stdout and message in rendered.stderr + rendered.stdout
