"""The USD loader on small real stages: implicit prims, orientation, normals, units, time samples,
visibility and purpose, each checked through a real render.

Implicit prims are compared with the analytic shape (sphere-traced signed distance functions):
coverage must agree except within one pixel of the silhouette, and shading (a headlight on a
Lambertian surface) within 2% where the surface faces the camera (n.l > 0.5; tessellation moves
normals by less than that there). The cone gets 4.5%: its apex vertices carry one normal per
segment, at the segment's middle, so interpolated normals miss the true azimuth by up to a quarter
segment (pi/128 rad for 64 segments), which is tan(60 deg) * pi/128 = 4.2% at n.l = 0.5.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import (assert_close, attr, box_mesh, camera, ground, light, material, mesh, pixel_rays,
                      plane_points, point_irradiance, prim, render, translate, write_stage, xform)
from renderer.io.usd import load_usd
from renderer.scene.camera import look_at

RHO = 0.5
LAMBERT = RHO / math.pi
BOUND = '    prepend apiSchemas = ["MaterialBindingAPI"]'


# -- implicit prims ---------------------------------------------------------------------------

def _local(p: np.ndarray, axis: str) -> np.ndarray:
    """Coordinates with the shape's axis last (any rotation will do: the shapes are symmetric)."""
    return np.roll(p, -{"Z": 0, "X": 1, "Y": 2}[axis], axis=-1)


def _box(p: np.ndarray, half) -> np.ndarray:
    q = np.abs(p) - np.asarray(half)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def _cylinder(p: np.ndarray, r: float, h: float) -> np.ndarray:
    d = np.stack([np.linalg.norm(p[..., :2], axis=-1) - r, np.abs(p[..., 2]) - h / 2], axis=-1)
    return np.minimum(d.max(axis=-1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=-1)


def _cone(p: np.ndarray, r: float, h: float) -> np.ndarray:
    """Base of radius r at z = -h/2, apex at +h/2 (Quilez's exact capped cone, top radius 0)."""
    q = np.stack([np.linalg.norm(p[..., :2], axis=-1), p[..., 2]], axis=-1)
    half = h / 2
    k1, k2 = np.array([0.0, half]), np.array([-r, h])
    ca = np.stack([q[..., 0] - np.minimum(q[..., 0], np.where(q[..., 1] < 0, r, 0.0)), np.abs(q[..., 1]) - half], -1)
    cb = q - k1 + k2 * np.clip(((k1 - q) @ k2) / (k2 @ k2), 0.0, 1.0)[..., None]
    sign = np.where((cb[..., 0] < 0) & (ca[..., 1] < 0), -1.0, 1.0)
    return sign * np.sqrt(np.minimum(np.sum(ca * ca, -1), np.sum(cb * cb, -1)))


def _capsule(p: np.ndarray, r: float, h: float) -> np.ndarray:
    axis_point = np.zeros_like(p)
    axis_point[..., 2] = np.clip(p[..., 2], -h / 2, h / 2)
    return np.linalg.norm(p - axis_point, axis=-1) - r


# type: authored attributes, signed distance of the analytic shape (world = object space here),
# shading tolerance
IMPLICIT = {
    "Cube": (["double size = 1.6"], lambda p: _box(p, [0.8, 0.8, 0.8]), 0.02),
    "Sphere": (["double radius = 1.2"], lambda p: np.linalg.norm(p, axis=-1) - 1.2, 0.02),
    "Cylinder": (["double radius = 0.7", "double height = 2.0", 'uniform token axis = "X"'],
                 lambda p: _cylinder(_local(p, "X"), 0.7, 2.0), 0.02),
    "Cone": (["double radius = 0.9", "double height = 1.8", 'uniform token axis = "Y"'],
             lambda p: _cone(_local(p, "Y"), 0.9, 1.8), 0.045),
    "Capsule": (["double radius = 0.5", "double height = 1.2"], lambda p: _capsule(p, 0.5, 1.2), 0.02),
    # axis Y: width along X, length along Z (UsdGeomPlane); a 0.1 mm thick slab for the gradient
    "Plane": (["double width = 2.4", "double length = 1.6", 'uniform token axis = "Y"'],
              lambda p: _box(p, [1.2, 1e-4, 0.8]), 0.02),
}
EYE = np.array([1.5, 3.5, 4.0])


def sphere_trace(sdf, origin: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hit mask, hit points) of rays against a signed distance function."""
    t = np.zeros(origin.shape[:-1])
    for _ in range(400):
        d = sdf(origin + t[..., None] * direction)
        t = np.where(t < 50.0, t + d, t)
    points = origin + t[..., None] * direction
    return np.abs(sdf(points)) < 1e-5, points


def sdf_normal(sdf, p: np.ndarray) -> np.ndarray:
    eps = 1e-6
    g = np.stack([sdf(p + e) - sdf(p - e) for e in np.eye(3) * eps], axis=-1)
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


def _grow(mask: np.ndarray) -> np.ndarray:
    """3x3 dilation."""
    out = mask.copy()
    padded = np.pad(mask, 1)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out |= padded[dy:dy + mask.shape[0], dx:dx + mask.shape[1]]
    return out


@pytest.mark.parametrize("type_name", list(IMPLICIT))
def test_implicit_prim_matches_the_analytic_shape(tmp_path, gl_ctx, type_name):
    attrs, sdf, tolerance = IMPLICIT[type_name]
    stage = write_stage(tmp_path, prim(type_name, "/Shape", *attrs, "rel material:binding = </Mat>", meta=BOUND),
                        material(diffuse=(RHO,) * 3), camera(eye=EYE),
                        light("DistantLight", "/Head", look_at(EYE, (0, 0, 0)), intensity=1.0, angle=0.0))
    img, r = render(stage, gl_ctx, size=96)
    assert r.scene.warnings == []
    origin, direction = pixel_rays(r)
    hit, points = sphere_trace(sdf, origin, direction)
    covered = img[..., 3] > 0
    assert hit.sum() > 400, "the analytic shape should fill a good part of the image"
    assert np.all(covered <= _grow(hit)), "rendered pixels more than 1 px outside the analytic silhouette"
    assert np.all(~_grow(~hit) <= covered), "analytic pixels more than 1 px inside the silhouette not rendered"

    normal = sdf_normal(sdf, points)
    to_light = EYE / np.linalg.norm(EYE)
    facing = (normal @ to_light) > 0.5  # the headlight comes from (nearly) the view direction
    inner = ~_grow(~(hit & covered)) & facing
    assert inner.sum() > 100
    expected = LAMBERT * np.maximum(normal @ to_light, 0.0)
    assert_close(img[..., 0][inner].astype(np.float64), expected[inner], rtol=tolerance, what=f"{type_name} shading")


# -- orientation ------------------------------------------------------------------------------

BOX = box_mesh((-0.5, -0.6, -0.4), (0.6, 0.9, 0.3))
PLACE = translate((0.3, 0.9, 0.2)) @ look_at((0, 0, 0), (-1.0, -0.4, -2.0))  # a rotation + translation
MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])
FLAT = 'uniform token subdivisionScheme = "none"'


def box_stage(folder, points, indices, transform, *lines, name: str = "scene.usda"):
    """The box over the ground, lit by one bulb; ``points=None`` leaves the box out."""
    box = [mesh("/Box", points, BOX[1], indices, xform(transform), FLAT, *lines)] if points is not None else []
    return write_stage(folder, ground(), material(diffuse=(RHO,) * 3), *box,
                       camera(eye=(1.0, 3.0, 5.0), target=(0.0, 0.5, 0.0)),
                       light("SphereLight", "/L", translate((2.0, 3.0, 3.0)), intensity=40.0, normalize=True),
                       name=name)


def _reversed(indices) -> list[int]:
    return [i for k in range(0, len(indices), 4) for i in indices[k:k + 4][::-1]]


@pytest.mark.parametrize("variant", ["right-handed", "left-handed", "mirrored", "mirrored-left-handed"])
def test_orientation_and_mirroring_face_outwards(tmp_path, gl_ctx, variant):
    """Each variant must equal the double-sided render (which cannot depend on winding) of the
    same world-space box: wrong facing would show the box's inside or leave it unlit."""
    points, _, indices = BOX
    left = ["uniform token orientation = \"leftHanded\""] if "left" in variant else []
    idx = _reversed(indices) if "left" in variant else indices
    world_points = points
    transform = PLACE
    if "mirrored" in variant:
        transform = PLACE @ MIRROR  # the object-space box is correct; the transform mirrors it
        world_points = points * np.array([-1.0, 1.0, 1.0])
        reference_idx = _reversed(indices)  # the mirror image, wound outwards, as plain geometry
    else:
        reference_idx = indices
    (tmp_path / "ref").mkdir()
    reference, _ = render(box_stage(tmp_path / "ref", world_points, reference_idx, PLACE,
                                    "uniform bool doubleSided = 1"), gl_ctx)
    img, _ = render(box_stage(tmp_path, points, idx, transform, *left), gl_ctx)
    no_box, _ = render(box_stage(tmp_path, None, None, None, name="ground.usda"), gl_ctx)
    box_pixels = np.any(reference != no_box, axis=-1)
    assert box_pixels.sum() > 300, "the box should cover a good part of the image"
    assert_close(img.astype(np.float64), reference.astype(np.float64), rtol=1e-4, what=variant)


# -- normals ----------------------------------------------------------------------------------

def _face_normals(points, indices) -> np.ndarray:
    quads = np.asarray(indices).reshape(-1, 4)
    n = np.cross(points[quads[:, 1]] - points[quads[:, 0]], points[quads[:, 2]] - points[quads[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_face_varying_uniform_and_computed_normals_agree(tmp_path, gl_ctx):
    points, _, indices = BOX
    faces = _face_normals(points, indices)
    as_list = lambda a: [tuple(v) for v in a]  # noqa: E731
    variants = {
        "computed": [],
        "faceVarying": [attr("normal3f[]", "primvars:normals", as_list(np.repeat(faces, 4, axis=0)))
                        + ' (\n    interpolation = "faceVarying"\n)'],
        "indexed-faceVarying": [attr("normal3f[]", "primvars:normals", as_list(3.0 * faces))
                                + ' (\n    interpolation = "faceVarying"\n)',
                                attr("int[]", "primvars:normals:indices", [int(i) for i in np.repeat(range(6), 4)])],
        "uniform": [attr("normal3f[]", "normals", as_list(faces)) + ' (\n    interpolation = "uniform"\n)'],
    }
    images = {}
    for name, lines in variants.items():
        (tmp_path / name).mkdir()
        images[name] = render(box_stage(tmp_path / name, points, indices, PLACE, *lines), gl_ctx)[0]
    lit = images["computed"][..., 0] > 0.01
    assert lit.sum() > 300
    for name in ("faceVarying", "indexed-faceVarying", "uniform"):
        assert_close(images[name].astype(np.float64), images["computed"].astype(np.float64), rtol=1e-5, what=name)


def test_vertex_normals_shade_the_surface(tmp_path, gl_ctx):
    """Authored (unnormalised) vertex normals tilt a flat quad's shading to the closed form."""
    n = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    normals = attr("normal3f[]", "normals", [tuple(2.0 * n)] * 4) + ' (\n    interpolation = "vertex"\n)'
    pos = (0.5, 2.0, 0.3)
    stage = write_stage(tmp_path, ground("/Ground", 100.0, 0.0, "/Mat", normals), material(diffuse=(RHO,) * 3),
                        camera(), light("SphereLight", "/L", translate(pos), intensity=10.0, normalize=True))
    img, r = render(stage, gl_ctx)
    assert_close(img[..., :3].astype(np.float64), LAMBERT * point_irradiance(plane_points(r), pos, [2.5] * 3, n))


# -- units and axes ---------------------------------------------------------------------------

Z_TO_Y = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # Z-up stage -> Y-up world


@pytest.mark.parametrize("up, mpu", [("Z", 1.0), ("Y", 0.01), ("Z", 0.01)], ids=["Z-up", "centimetres", "Z-up-cm"])
def test_units_and_up_axis_give_the_same_image(tmp_path, gl_ctx, up, mpu):
    """The same scene authored as a user would in another frame (rotations stay rotations,
    lengths are in stage units) renders like the metre, Y-up original."""
    to_world = (Z_TO_Y if up == "Z" else np.eye(4)) @ np.diag([mpu, mpu, mpu, 1.0])
    to_stage = np.linalg.inv(to_world)

    def place(m: np.ndarray) -> np.ndarray:
        """A light's or camera's world (Y-up, metre) transform as authored in the stage: a rotation
        (their axes are conventions: a camera looks down its -Z in any stage) and a translation in
        stage units."""
        out = np.linalg.inv(to_world[:3, :3] / mpu) @ m[:3, :3]
        authored = np.eye(4)
        authored[:3, :3] = out
        authored[:3, 3] = (to_stage @ np.append(m[:3, 3], 1.0))[:3]
        return authored

    def stage(folder, f):
        box_points = (np.c_[BOX[0], np.ones(8)] @ f["points"].T)[:, :3]
        ground_pts = (np.c_[np.array([(-50, 0, -50), (-50, 0, 50), (50, 0, 50), (50, 0, -50)], float),
                            np.ones(4)] @ f["points"].T)[:, :3]
        cam_m = f["place"](look_at((0.0, 4.0, 6.0), (0.0, 0.0, 0.0)))
        return write_stage(
            folder, mesh("/Ground", ground_pts, [4], [0, 1, 2, 3]), material(diffuse=(RHO,) * 3),
            mesh("/Box", box_points, BOX[1], BOX[2], xform(f["points"] @ PLACE @ np.linalg.inv(f["points"])), FLAT),
            prim("Camera", "/Cam", xform(cam_m), attr("float", "focalLength", 20.0),
                 attr("float", "horizontalAperture", 20.0), attr("float", "verticalAperture", 20.0),
                 attr("float2", "clippingRange", (0.01 / f["mpu"], 1000.0 / f["mpu"]))),
            light("SphereLight", "/Bulb", f["place"](translate((1.0, 1.5, 1.0))), intensity=30.0,
                  radius=0.1 / f["mpu"]),
            light("RectLight", "/Panel", f["place"](look_at((-1.5, 2.0, 0.5), (0.0, 0.0, 0.0))), intensity=8.0,
                  width=0.5 / f["mpu"], height=0.3 / f["mpu"]),
            light("DistantLight", "/Sun", f["place"](look_at((1.0, 3.0, 2.0), (0.0, 0.0, 0.0))), intensity=0.3,
                  angle=0.0),
            up=f["up"], meters_per_unit=f["mpu"])

    identity = dict(points=np.eye(4), place=lambda m: m, up="Y", mpu=1.0)
    other = dict(points=to_stage, place=place, up=up, mpu=mpu)
    (tmp_path / "m").mkdir()
    (tmp_path / "o").mkdir()
    reference, _ = render(stage(tmp_path / "m", identity), gl_ctx)
    img, _ = render(stage(tmp_path / "o", other), gl_ctx)
    assert reference[..., 0].max() > 0.05
    assert_close(img[..., :3].astype(np.float64), reference[..., :3].astype(np.float64), rtol=1e-3,
                 what=f"upAxis {up}, metersPerUnit {mpu}")


# -- time samples -----------------------------------------------------------------------------

@pytest.mark.parametrize("t, weight", [(0.0, 0.0), (1.0, 0.0), (6.0, 0.5), (8.5, 0.75), (11.0, 1.0), (15.0, 1.0)])
def test_time_samples_interpolate_linearly_and_hold_outside(tmp_path, gl_ctx, t, weight):
    """A light moving from (-1, 2, 0) to (3, 2, 0) while its intensity goes 10 -> 30, and the
    ground sinking from y = 0 to y = -1, between time codes 1 and 11."""
    ground_moves = attr("double3", "xformOp:translate", {1.0: (0.0, 0.0, 0.0), 11.0: (0.0, -1.0, 0.0)}) \
        + '\nuniform token[] xformOpOrder = ["xformOp:translate"]'
    light_moves = attr("double3", "xformOp:translate", {1.0: (-1.0, 2.0, 0.0), 11.0: (3.0, 2.0, 0.0)}) \
        + '\nuniform token[] xformOpOrder = ["xformOp:translate"]'
    stage = write_stage(tmp_path, ground("/Ground", 100.0, 0.0, "/Mat", ground_moves), material(diffuse=(RHO,) * 3),
                        camera(), light("SphereLight", "/L", None, light_moves, intensity={1.0: 10.0, 11.0: 30.0},
                                        normalize=True), start=1.0, end=11.0)
    img, r = render(stage, gl_ctx, t=t)
    position = np.array([-1.0, 2.0, 0.0]) + weight * np.array([4.0, 0.0, 0.0])
    intensity = 10.0 + weight * 20.0
    points = plane_points(r, point=(0.0, -weight, 0.0), t=t)
    assert_close(img[..., :3].astype(np.float64), LAMBERT * point_irradiance(points, position, [intensity / 4] * 3),
                 what=f"time {t}")


# -- lights that are off, purposes that are not rendered -------------------------------------

POS = (0.5, 2.0, 0.3)


def _only_light_a(r) -> np.ndarray:
    return LAMBERT * point_irradiance(plane_points(r), POS, [2.5] * 3)


def test_inactive_and_invisible_lights_are_off(tmp_path, gl_ctx):
    others = dict(intensity=50.0, normalize=True)
    stage = write_stage(
        tmp_path, ground(), material(diffuse=(RHO,) * 3), camera(),
        light("SphereLight", "/A", translate(POS), intensity=10.0, normalize=True),
        light("SphereLight", "/Inactive", translate((-1, 1, 0)), meta="    active = false", **others),
        light("SphereLight", "/Invisible", translate((1, 1, 1)), 'token visibility = "invisible"', **others),
        prim("Xform", "/Hidden", 'token visibility = "invisible"',
             light("DistantLight", "/Child", look_at((0, 1, 0), (0, 0, 0)), intensity=3.0)),
        light("SphereLight", "/Blinks", translate((-2, 1, 1)),
              'token visibility.timeSamples = {1: "inherited", 6: "invisible"}', **others),
        start=1.0, end=11.0)
    img, r = render(stage, gl_ctx, t=8.0)
    assert_close(img[..., :3].astype(np.float64), _only_light_a(r), what="after /Blinks turned invisible")
    on = r.frame(3.0)
    extra = LAMBERT * point_irradiance(plane_points(r), (-2, 1, 1), [12.5] * 3)
    assert_close(on[..., :3].astype(np.float64), _only_light_a(r) + extra, what="before /Blinks turned invisible")


def test_guide_and_proxy_purposes_are_skipped(tmp_path, gl_ctx):
    """Quads between the camera and the ground would hide it if guide/proxy prims were drawn."""
    def blocker(path: str, purpose: str | None) -> str:
        lines = [f'uniform token purpose = "{purpose}"'] if purpose else []
        return mesh(path, [(-5, 1, -5), (-5, 1, 5), (5, 1, 5), (5, 1, -5)], [4], [0, 1, 2, 3], *lines,
                    "uniform bool doubleSided = 1")

    scene_lights = [light("SphereLight", "/A", translate(POS), intensity=10.0, normalize=True)]
    nested = prim("Xform", "/Guides", 'uniform token purpose = "guide"', blocker("/Inherits", None))
    stage = write_stage(tmp_path, ground(), material(diffuse=(RHO,) * 3), camera(), *scene_lights,
                        blocker("/Guide", "guide"), blocker("/Proxy", "proxy"), nested)
    img, r = render(stage, gl_ctx)
    assert_close(img[..., :3].astype(np.float64), _only_light_a(r), what="guide/proxy skipped")
    assert [i.path for i in r.scene.instances] == ["/Ground"]

    (tmp_path / "render").mkdir()
    shown = write_stage(tmp_path / "render", ground(), material(diffuse=(RHO,) * 3), camera(), *scene_lights,
                        blocker("/Render", "render"))
    img, r = render(shown, gl_ctx)
    assert [i.path for i in r.scene.instances] == ["/Ground", "/Render"]
    assert not np.allclose(img[..., :3], _only_light_a(r), rtol=0.01)


def test_loader_reads_a_stage_without_rendering(tmp_path):
    """The Scene carries what the stage says: lights in order with their kinds, the camera path."""
    stage = write_stage(tmp_path, ground(), material(), camera(),
                        light("SphereLight", "/A", translate(POS), intensity=10.0),
                        light("DistantLight", "/B", None, intensity=2.0))
    scene = load_usd(stage)
    assert [(l.path, l.kind) for l in scene.lights] == [("/A", "sphere"), ("/B", "distant")]
    assert [c.path for c in scene.cameras] == ["/Cam"]
    assert scene.materials[scene.instances[0].material].name == "/Mat"
