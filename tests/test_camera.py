"""The rasterizer's clipping range, narrowed to what the camera can see (no GL: pure numpy).

A tiny authored near plane spends a 24-bit depth buffer's precision on empty space; the range is
narrowed to the depths of the visible parts of the instances' bounds, and never past the camera's."""
from __future__ import annotations

import math

import numpy as np

from renderer.scene.camera import fitted_clipping_range, look_at, vertical_fov, view_matrix
from renderer.scene.model import Camera
from renderer.scene.track import Track
from renderer.scene.frame import camera_state

UNIT = (np.array([-0.5, -0.5, -0.5]), np.array([0.5, 0.5, 0.5]))


def _camera(eye, target, near=1e-4, far=1e5):
    return camera_state(Camera("/cam", Track.constant(look_at(eye, target)), near=near, far=far), 1.0)


def _box(cam, translate, scale=(1.0, 1.0, 1.0)):
    model = np.diag([*scale, 1.0])
    model[:3, 3] = translate
    return UNIT, view_matrix(cam) @ model


def test_a_box_in_front_narrows_the_range_to_its_depths_with_a_margin():
    cam = _camera((0, 0, 0), (0, 0, -1))
    near, far = fitted_clipping_range(cam, 1.0, [_box(cam, (0, 0, -10))])
    assert math.isclose(near, 9.5 * 0.99, rel_tol=1e-12) and math.isclose(far, 10.5 * 1.01, rel_tol=1e-12)


def test_the_camera_inside_a_box_keeps_the_authored_near_plane():
    cam = _camera((0, 0, 0), (0, 0, -1))
    near, far = fitted_clipping_range(cam, 1.0, [_box(cam, (0, 0, 0), (20, 20, 20))])
    assert near == 1e-4 and math.isclose(far, 10.0 * 1.01, rel_tol=1e-9)


def test_a_ground_under_the_camera_is_seen_from_where_the_frustum_meets_it():
    """Camera 2 m above a 100 m ground, looking level: the ground's nearest visible point is where
    the frustum's lower plane meets it, at depth 2 / tan(fov / 2); the bounds behind do not count."""
    cam = _camera((0, 2, 0), (0, 2, -1))
    ground = _box(cam, (0, -0.005, 0), (100, 0.01, 100))
    near, far = fitted_clipping_range(cam, 1.0, [ground])
    expected = 2.0 / math.tan(vertical_fov(cam, 1.0) / 2.0)
    assert math.isclose(near, 0.99 * expected, rel_tol=1e-3)
    assert math.isclose(far, 50.0 * 1.01, rel_tol=1e-9)


def test_nothing_in_view_or_nothing_at_all_keeps_the_camera_range():
    cam = _camera((0, 0, 0), (0, 0, -1), near=0.1, far=1e4)
    assert fitted_clipping_range(cam, 1.0, [_box(cam, (0, 0, 10))]) == (0.1, 1e4)  # behind the camera
    assert fitted_clipping_range(cam, 1.0, []) == (0.1, 1e4)


def test_the_range_never_widens_past_the_authored_one():
    cam = _camera((0, 0, 0), (0, 0, -1), near=9.8, far=10.2)
    assert fitted_clipping_range(cam, 1.0, [_box(cam, (0, 0, -10))]) == (9.8, 10.2)
