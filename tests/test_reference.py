"""The exact reference renderer against closed forms on hand-built scenes (Embree, real rays)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from renderer.reference import RayScene, render, sphere_directions
from renderer.scene import (DISTANT, PHONG, SPHERE, Camera, Instance, Light, Material, Mesh,
                            Scene, ShadowSettings, Track)
from renderer.scene.camera import look_at
from renderer.scene.frame import material_state

W, H = 64, 48  # 4:3, the camera's aperture aspect, so the fit keeps the vertical aperture
FOCAL, V_APERTURE = 20.0, 15.0
# Shadow rays start OFFSET (1e-5) times the hit triangle's coordinate size (20 m for the 40 m
# floor) off the surface, which moves a shadow edge by about that much: 2e-4 m here, so points
# closer than EDGE to an analytic edge are left out (a pixel here covers >= 0.02 m of floor).
EDGE = 1e-3


def quad(size: float, height: float = 0.0) -> Mesh:
    """A square in the XZ plane at y = height, facing +Y (counter-clockwise seen from above)."""
    s = size / 2.0
    pts = np.array([[-s, height, -s], [-s, height, s], [s, height, s], [s, height, -s]], dtype=np.float64)
    return Mesh("quad", pts, np.tile([0.0, 1.0, 0.0], (4, 1)), np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32))


def box(lo, hi) -> Mesh:
    """An axis-aligned box with outward faces and flat normals (4 vertices per face)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pts, nrm, tris = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            corners = []
            for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
                c = np.where(sign > 0, hi, lo).astype(float).copy()
                c[u] = (lo, hi)[a][u]
                c[v] = (lo, hi)[b][v]
                corners.append(c)
            normal = np.zeros(3)
            normal[axis] = sign
            if np.dot(np.cross(corners[1] - corners[0], corners[2] - corners[0]), normal) < 0:
                corners = corners[::-1]
            k = len(pts)
            pts += corners
            nrm += [normal] * 4
            tris += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return Mesh("box", np.array(pts), np.array(nrm), np.array(tris, dtype=np.int32))


def lambert(albedo: float) -> Material:
    return Material("lambert", diffuse_color=Track.constant((albedo,) * 3), use_specular_workflow=True)


def camera(eye, target) -> Camera:
    return Camera("/cam", Track.constant(look_at(eye, target)), focal_length=Track.constant(FOCAL),
                  horizontal_aperture=Track.constant(V_APERTURE * W / H),
                  vertical_aperture=Track.constant(V_APERTURE))


def scene(meshes, lights, cam, materials=None, **instance_args) -> Scene:
    materials = materials or [lambert(0.5)]
    instances = [Instance(f"/obj{i}", i, min(i, len(materials) - 1), Track.constant(np.eye(4)), **instance_args)
                 for i in range(len(meshes))]
    return Scene("test", meshes=list(meshes), materials=materials, instances=instances,
                 lights=list(lights), cameras=[cam])


def distant(to_light, **kw) -> Light:
    return Light("/sun", DISTANT, Track.constant(look_at(to_light, (0.0, 0.0, 0.0))), angle=Track.constant(0.0), **kw)


def point(position, **kw) -> Light:
    m = np.eye(4)
    m[:3, 3] = position
    return Light("/bulb", SPHERE, Track.constant(m), normalize=True, treat_as_point=True, **kw)


def floor_rays(cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Independent pinhole geometry: pixel-centre rays of ``cam`` meeting the plane y = 0.
    Returns (hit points (H*W, 3), whether the ray goes down)."""
    tan_y = V_APERTURE / 2.0 / FOCAL
    x = ((np.arange(W) + 0.5) / W * 2.0 - 1.0) * tan_y * W / H
    y = (1.0 - (np.arange(H) + 0.5) / H * 2.0) * tan_y
    xx, yy = np.meshgrid(x, y)
    c2w = cam.transform.at(1.0)
    d = np.stack([xx.ravel(), yy.ravel(), -np.ones(xx.size)], axis=1) @ c2w[:3, :3].T
    eye = c2w[:3, 3]
    t = -eye[1] / d[:, 1]
    return eye + t[:, None] * d, t > 0


def test_point_light_over_lambertian_plane_is_rho_over_pi_j_cos_over_d2():
    cam = camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    light = point((0.3, 1.5, -0.2), intensity=Track.constant(10.0))  # normalized: J = 10 / 4
    ref = render(scene([quad(40.0)], [light], cam), 1.0, W, H)
    p, down = floor_rays(cam)
    assert down.all()
    to = np.array([0.3, 1.5, -0.2]) - p
    d2 = np.sum(to * to, axis=1)
    expected = 0.5 / math.pi * 2.5 * (to[:, 1] / np.sqrt(d2)) / d2
    got = ref.beauty[..., :3].reshape(-1, 3)
    assert np.max(np.abs(got - expected[:, None]) / expected[:, None]) < 1e-6
    assert np.all(ref.beauty[..., 3] == 1.0)
    assert np.all(ref.visibility["/bulb"] == 1.0)


def test_background_is_rgba_zero_and_visibility_nan():
    cam = camera((0.0, 3.0, 4.0), (0.0, 3.0, 0.0))  # looking at the horizon of a 40 m floor
    ref = render(scene([quad(40.0)], [point((0.0, 1.0, 0.0))], cam), 1.0, W, H)
    p, down = floor_rays(cam)
    on = (down & (np.max(np.abs(p[:, [0, 2]]), axis=1) < 20.0)).reshape(H, W)
    assert 0 < np.count_nonzero(on) < on.size
    assert np.all(ref.beauty[~on] == 0.0)
    assert np.all(np.isnan(ref.visibility["/bulb"][~on]))
    assert np.all(ref.beauty[on][:, 3] == 1.0) and np.all(ref.visibility["/bulb"][on] == 1.0)


@pytest.mark.parametrize("tilt_deg", [0.0, 37.0])
@pytest.mark.parametrize("grazing_deg", [85.0, 89.9])
def test_unoccluded_plane_is_fully_lit_at_grazing_light(tilt_deg, grazing_deg):
    """No acne: every pixel of a lone (tilted) plane is lit by a light far off its normal."""
    c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # about Z, plane normal -> rot @ +Y
    mesh = quad(40.0)
    mesh = Mesh("tilted", mesh.points @ rot.T + 0.37, mesh.normals @ rot.T, mesh.triangles)
    g = math.radians(grazing_deg)
    to_light = rot @ np.array([0.0, math.cos(g), math.sin(g)])
    normal = rot @ np.array([0.0, 1.0, 0.0])
    cam = camera(0.37 + 4.0 * normal + np.array([0.0, 0.0, 3.0]), np.full(3, 0.37))
    ref = render(scene([mesh], [distant(to_light, intensity=Track.constant(3.0))], cam), 1.0, W, H)
    assert np.all(ref.visibility["/sun"] == 1.0)
    expected = 0.5 / math.pi * 3.0 * math.cos(g)
    assert np.allclose(ref.beauty[..., :3], expected, rtol=1e-6, atol=0.0)


def test_box_shadow_under_point_light_matches_projected_edges():
    """A unit box [-0.5, 0.5] x [0, 1] x [-0.5, 0.5] under a point at height 3: its top square
    projects to |x|, |z| < 0.75 on the floor; the visibility is exactly 0 inside, 1 outside."""
    cam = camera((2.0, 4.0, 5.0), (0.0, 0.0, 0.0))
    sc = scene([quad(40.0), box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))], [point((0.0, 3.0, 0.0))], cam)
    ref = render(sc, 1.0, 4 * W, 4 * H)
    hits = ref.hits
    vis = ref.visibility["/bulb"].ravel()[hits.pixels]
    on_floor = hits.instance == 0
    x, z = hits.position[on_floor, 0], hits.position[on_floor, 2]
    inside = np.maximum(np.abs(x), np.abs(z)) < 0.75
    margin = np.abs(np.maximum(np.abs(x), np.abs(z)) - 0.75) > EDGE
    assert np.count_nonzero(inside & margin) > 200 and np.count_nonzero(~inside) > 1000
    assert np.all(vis[on_floor][inside & margin] == 0.0)
    assert np.all(vis[on_floor][~inside & margin] == 1.0)
    assert np.all(ref.beauty.reshape(-1, 4)[hits.pixels[on_floor][inside & margin], :3] == 0.0)
    # the box's top faces the light and is lit; its side faces see it at a grazing-away angle
    box_hits = hits.instance == 1
    top = box_hits & np.isclose(hits.normal[:, 1], 1.0)
    sides = box_hits & np.isclose(hits.normal[:, 1], 0.0)
    assert np.all(vis[top] == 1.0) and np.count_nonzero(top) > 0
    assert np.all(np.isnan(vis[sides])) and np.count_nonzero(sides) > 0


def test_box_shadow_under_distant_light_is_the_swept_footprint_and_facing_away_is_nan():
    """Light towards (1, 2, 0): the top square shifts by -0.5 in x, so the visible floor is in
    shadow exactly for -1 < x < -0.5, |z| < 0.5; the box's -X face looks away from the light."""
    cam = camera((-4.0, 3.0, 3.0), (0.0, 0.3, 0.0))
    sc = scene([quad(40.0), box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))], [distant((1.0, 2.0, 0.0))], cam)
    ref = render(sc, 1.0, 4 * W, 4 * H)
    hits = ref.hits
    vis = ref.visibility["/sun"].ravel()[hits.pixels]
    floor = hits.instance == 0
    x, z = hits.position[floor, 0], hits.position[floor, 2]
    inside = (x > -1.0) & (x < 0.5) & (np.abs(z) < 0.5)
    margin = (np.minimum(np.abs(x + 1.0), np.abs(x - 0.5)) > EDGE) & (np.abs(np.abs(z) - 0.5) > EDGE)
    assert np.count_nonzero(inside & margin) > 200
    assert np.all(vis[floor][inside & margin] == 0.0)
    assert np.all(vis[floor][~inside & margin] == 1.0)
    facing_away = (hits.instance == 1) & np.isclose(hits.normal[:, 0], -1.0)
    assert np.count_nonzero(facing_away) > 100 and np.all(np.isnan(vis[facing_away]))


def test_shadow_settings_enable_color_distance_falloff_and_cast_shadows():
    """A unit plate at height 1, light towards (1, 1, 0): its shadow is the floor square shifted
    by -1 in x, and the occluder lies sqrt(2) along each shadow ray."""
    plate = quad(1.0, height=1.0)
    e = 0.5 / math.pi * 2.0

    def floor_value(shadow=None, **inst):
        light = distant((1.0, 1.0, 0.0), intensity=Track.constant(2.0), shadow=shadow or ShadowSettings())
        sc = scene([quad(40.0), plate], [light], camera((0.0, 5.0, 0.01), (0.0, 0.0, 0.0)), **inst)
        ref = render(sc, 1.0, 4 * W, 4 * H)
        h = ref.hits
        sel = (h.instance == 0) & (np.abs(h.position[:, 0] + 1.0) < 0.3) & (np.abs(h.position[:, 2]) < 0.3)
        vis = ref.visibility["/sun"].ravel()[h.pixels[sel]]
        rgb = ref.beauty.reshape(-1, 4)[h.pixels[sel], :3]
        return vis, rgb

    lit = e * math.cos(math.pi / 4)
    vis, rgb = floor_value()
    assert vis.size > 50 and np.all(vis == 0.0) and np.all(rgb == 0.0)
    vis, rgb = floor_value(ShadowSettings(enable=Track.constant(False)))
    assert np.all(vis == 1.0) and np.allclose(rgb, lit, rtol=1e-6)
    vis, rgb = floor_value(cast_shadows=False)
    assert np.all(vis == 1.0)
    vis, rgb = floor_value(ShadowSettings(color=Track.constant((0.25, 0.5, 1.0))))
    assert np.all(vis == 0.0) and np.allclose(rgb, lit * np.array([0.25, 0.5, 1.0]), rtol=1e-6)
    vis, _ = floor_value(ShadowSettings(distance=Track.constant(1.2)))  # occluder at 1.414 > 1.2
    assert np.all(vis == 1.0)
    # falloff is the size of the fading zone just inside the distance (UsdLux ShadowAPI)
    vis, _ = floor_value(ShadowSettings(distance=Track.constant(2.0), falloff=Track.constant(1.0),
                                        falloff_gamma=Track.constant(2.0)))
    expected = 1.0 - ((2.0 - math.sqrt(2.0)) / 1.0) ** 2
    assert np.allclose(vis, expected, rtol=1e-6)
    vis, _ = floor_value(ShadowSettings(distance=Track.constant(2.0), falloff=Track.constant(0.5)))
    assert np.all(vis == 0.0)  # the occluder (1.414) is nearer than the zone (1.5 .. 2): full shadow
    vis, _ = floor_value(ShadowSettings(distance=Track.constant(2.0), falloff=Track.constant(5.0)))
    assert np.allclose(vis, 1.0 - (2.0 - math.sqrt(2.0)) / 2.0, rtol=1e-6)  # the zone is clamped to 2


def disc(radius: float, height: float, segments: int = 512) -> Mesh:
    """A polygonal disc in the plane y = height, facing down."""
    a = np.arange(segments) * (2.0 * math.pi / segments)
    rim = np.stack([radius * np.cos(a), np.full(segments, height), radius * np.sin(a)], axis=1)
    pts = np.vstack([[0.0, height, 0.0], rim])
    tris = np.stack([np.zeros(segments), 1 + np.arange(segments), 1 + (np.arange(segments) + 1) % segments], axis=1)
    return Mesh("disc", pts, np.tile([0.0, -1.0, 0.0], (segments + 1, 1)), tris.astype(np.int32))


def test_hemisphere_integral_unoccluded_and_under_a_disc():
    """Cosine-weighted: pi unoccluded, pi * h^2 / (R^2 + h^2) under a disc of radius R at height h
    (its blocked cosine fraction is sin^2 of its half-angle); uniform: 2 pi unoccluded. Fibonacci
    quadrature with 20000 directions: 1e-3 relative."""
    rays = RayScene(scene([quad(40.0), disc(1.0, 2.0)], [], camera((0, 3, 4), (0, 0, 0))), 1.0)
    dirs, weights = sphere_directions(20000)
    points = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])  # under the disc; above it, open sky
    up = np.tile([0.0, 1.0, 0.0], (2, 1))
    cosine = rays.hemisphere_integral(points, up, dirs, weights)[:, 0]
    uniform = rays.hemisphere_integral(points, up, dirs, weights, cosine=False)[:, 0]
    assert abs(cosine[0] / (math.pi * 4.0 / 5.0) - 1.0) < 1e-3
    assert abs(cosine[1] / math.pi - 1.0) < 1e-3 and abs(uniform[1] / (2.0 * math.pi) - 1.0) < 1e-3
    # with values (S, K): the first-order moment of the open sky, integral of cos^2 = 2 pi / 3
    moment = rays.hemisphere_integral(points[1:], up[1:], dirs, weights, dirs[:, 1:2])[0, 0]
    assert abs(moment / (2.0 * math.pi / 3.0) - 1.0) < 1e-3


def test_occluded_follows_an_animated_caster():
    cam = camera((0, 3, 4), (0, 0, 0))
    sc = scene([quad(40.0), box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))], [], cam)
    moved = np.eye(4)
    moved[0, 3] = 2.0
    sc.instances[1].transform = Track.sampled([1.0, 2.0], [np.eye(4), moved])
    ground = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    up = np.tile([0.0, 1.0, 0.0], (3, 1))
    assert RayScene(sc, 1.0).occluded(ground, up, 10.0, up).tolist() == [True, False, False]
    assert RayScene(sc, 2.0).occluded(ground, up, 10.0, up).tolist() == [False, True, False]
    assert RayScene(sc, 1.5).occluded(ground, up, 10.0, up).tolist() == [False, False, True]
    assert RayScene(sc, 1.0).occluded(ground, up, 0.5, up).tolist() == [False, False, False]  # tmax


def test_a_light_on_a_surface_is_not_shadowed_by_it():
    """Rays from above ending exactly on the box's top (y = 1) reach it; rays ending 0.1 inside
    the box do not."""
    sc = scene([quad(40.0), box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))], [], camera((0, 3, 4), (0, 0, 0)))
    rays = RayScene(sc, 1.0)
    ground = np.array([[3.0, 3.0, 0.0], [0.0, 2.0, 0.0]])
    light = np.array([0.2, 1.0, 0.1])
    to = light - ground
    assert rays.occluded(ground, to, np.linalg.norm(to, axis=1), np.array([[0, 1.0, 0], [0, 1.0, 0]])).tolist() \
        == [False, False]
    below = np.array([0.2, 0.9, 0.1]) - ground
    assert rays.occluded(ground, below, np.linalg.norm(below, axis=1), np.array([[0, 1.0, 0], [0, 1.0, 0]])).tolist() \
        == [True, True]


def test_spot_cone_edge_and_softness():
    """A spot 2 m above the floor pointing down, cone 30 deg: lit exactly for r < 2 tan 30;
    with softness 0.5 the cone is smoothstep(cos 30, cos 15, cos theta)."""
    cam = camera((0.0, 4.0, 3.0), (0.0, 0.0, 0.0))
    spot = Light("/spot", SPHERE, Track.constant(look_at((0.0, 2.0, 0.0), (0.0, 0.0, 0.0))), normalize=True,
                 treat_as_point=True, intensity=Track.constant(4.0), cone_angle=Track.constant(30.0))
    ref = render(scene([quad(40.0)], [spot], cam), 1.0, 2 * W, 2 * H)
    h = ref.hits
    r = np.hypot(h.position[:, 0], h.position[:, 2])
    vis = ref.visibility["/spot"].ravel()[h.pixels]
    edge = 2.0 * math.tan(math.radians(30.0))
    inside, outside = r < edge - EDGE, r > edge + EDGE
    assert np.count_nonzero(inside) > 100 and np.all(vis[inside] == 1.0)
    assert np.all(np.isnan(vis[outside])) and np.all(ref.beauty.reshape(-1, 4)[h.pixels[outside], :3] == 0.0)
    spot.cone_softness = Track.constant(0.5)
    ref = render(scene([quad(40.0)], [spot], cam), 1.0, 2 * W, 2 * H)
    cos_t = 2.0 / np.hypot(r, 2.0)
    lo, hi = math.cos(math.radians(30.0)), math.cos(math.radians(15.0))
    x = np.clip((cos_t - lo) / (hi - lo), 0.0, 1.0)
    expected = 0.5 / math.pi * 1.0 * x * x * (3 - 2 * x) * cos_t ** 3 / 4.0  # J cos / d^2, d = 2 / cos
    got = ref.beauty.reshape(-1, 4)[h.pixels, 0]
    assert np.count_nonzero((x > 0.0) & (x < 1.0)) > 50
    assert np.allclose(got, expected, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("model", ["blinn-phong", PHONG])
def test_specular_lobes_and_material_mapping(model):
    """Metallic workflow, diffuse 0.6, metallic 0.25, roughness 0.6 (k_d = 0.45, k_s = 0.18,
    n = 2 / 0.36^2 - 2) under a distant light; the lobe evaluated independently per pixel."""
    cam = camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    mat = Material("metal", diffuse_color=Track.constant((0.6, 0.6, 0.6)), metallic=Track.constant(0.25),
                   roughness=Track.constant(0.6))
    to_light = np.array([0.0, 2.0, -1.0]) / math.sqrt(5.0)
    light = distant(to_light, intensity=Track.constant(2.0), specular=Track.constant(0.5))
    sc = scene([quad(40.0)], [light], cam, materials=[mat])
    sc.specular_model = model
    ref = render(sc, 1.0, W, H)
    p, _ = floor_rays(cam)
    v = cam.transform.at(1.0)[:3, 3] - p
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    n_up = np.array([0.0, 1.0, 0.0])
    if model == PHONG:
        c = (2.0 * to_light[1] * n_up - to_light) @ v.T
    else:
        half = to_light + v
        c = half[:, 1] / np.linalg.norm(half, axis=1)
    n = 2.0 / 0.36 ** 2 - 2.0
    expected = 2.0 * (0.45 / math.pi * to_light[1] + 0.5 * 0.18 * np.maximum(c, 0.0) ** n)
    assert np.allclose(ref.beauty[..., 0].ravel(), expected, rtol=1e-6)
    assert np.ptp(expected) > 0.05  # the highlight is in view


def test_back_faces_culled_or_shaded_with_own_normal_and_double_sided_flip():
    """The floor seen from below with a light below it: culled by default (background), black
    with its own normal when not culled, lit with the flipped normal when double-sided."""
    cam = camera((0.0, -3.0, 4.0), (0.0, 0.0, 0.0))
    below = point((0.0, -1.0, 0.0), intensity=Track.constant(4.0))
    sc = scene([quad(40.0)], [below], cam)
    assert np.all(render(sc, 1.0, W, H).beauty == 0.0)
    ref = render(sc, 1.0, W, H, cull_back_faces=False)
    assert np.all(ref.beauty[..., 3] == 1.0) and np.all(ref.beauty[..., :3] == 0.0)
    assert np.all(np.isnan(ref.visibility["/bulb"]))
    sc.instances[0].double_sided = True
    ref = render(sc, 1.0, W, H)
    p, _ = floor_rays(cam)
    to = np.array([0.0, -1.0, 0.0]) - p
    d2 = np.sum(to * to, axis=1)
    assert np.allclose(ref.beauty[..., 2].ravel(), 0.5 / math.pi * (-to[:, 1]) / d2 ** 1.5, rtol=1e-6)


def test_mirrored_instance_culls_and_shades_like_the_unmirrored_one():
    cam = camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    light = point((0.3, 1.5, -0.2))
    plain = render(scene([quad(40.0)], [light], cam), 1.0, W, H).beauty
    sc = scene([quad(40.0)], [light], cam)
    sc.instances[0].transform = Track.constant(np.diag([-1.0, 1.0, 1.0, 1.0]))
    mirrored = render(sc, 1.0, W, H).beauty
    assert np.all(plain[..., 3] == 1.0)
    assert np.allclose(mirrored, plain, rtol=1e-6, atol=0.0)


def test_dome_ambient_and_emission_add_unshadowed():
    """Radiance = emissive + k_d (ambient + L_dome), whatever occludes the dome."""
    cam = camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    mat = Material("glow", diffuse_color=Track.constant((0.5, 0.25, 1.0)), use_specular_workflow=True,
                   emissive_color=Track.constant((0.1, 0.2, 0.3)))
    dome = Light("/dome", "dome", Track.constant(np.eye(4)), intensity=Track.constant(0.5),
                 color=Track.constant((1.0, 2.0, 4.0)))
    sc = scene([quad(40.0), quad(1.0, height=0.5)], [dome], cam, materials=[mat])
    sc.ambient = Track.constant((0.1, 0.1, 0.1))
    ref = render(sc, 1.0, W, H)
    expected = np.array([0.1, 0.2, 0.3]) + np.array([0.5, 0.25, 1.0]) * (0.1 + 0.5 * np.array([1.0, 2.0, 4.0]))
    assert np.allclose(ref.beauty[..., :3], expected.astype(np.float32), rtol=1e-6, atol=0.0)
    assert ref.visibility == {}


def test_bad_camera_and_image_size_are_reported():
    from renderer.errors import RenderError, SceneError

    cam = camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    sc = scene([quad(40.0)], [], cam)
    with pytest.raises(RenderError, match="empty"):
        render(sc, 1.0, 0, H)
    cam.focal_length = Track.constant(0.0)
    with pytest.raises(SceneError, match="focal length") as err:
        render(sc, 1.0, W, H)
    assert err.value.where == "/cam"
    with pytest.raises(SceneError, match="no camera"):
        render(sc, 1.0, W, H, camera="/nope")


def test_culled_back_face_is_seen_through_yet_still_casts_its_shadow():
    """A plate facing down at y = 1 seen from above: the camera sees the floor through it, and the
    floor under it is shadowed from a light straight above (shadow rays stop at either side)."""
    up = quad(1.0, height=1.0)
    down = Mesh("down", up.points, -up.normals, up.triangles[:, ::-1].copy())
    cam = camera((0.0, 5.0, 0.01), (0.0, 0.0, 0.0))
    ref = render(scene([quad(40.0), down], [distant((0.0, 1.0, 0.0))], cam), 1.0, W, H)
    h = ref.hits
    assert len(h.pixels) == W * H and np.all(h.instance == 0) and np.allclose(h.position[:, 1], 0.0, atol=1e-12)
    under = np.max(np.abs(h.position[:, [0, 2]]), axis=1)
    vis = ref.visibility["/sun"].ravel()[h.pixels]
    assert np.count_nonzero(under < 0.5 - EDGE) > 20
    assert np.all(vis[under < 0.5 - EDGE] == 0.0) and np.all(vis[under > 0.5 + EDGE] == 1.0)


@pytest.mark.parametrize("metallic", [0.7, 1.0, 1.5])
def test_a_metallic_material_renders_as_the_reference(gl_ctx, metallic):
    """A coloured metallic-workflow floor under a point light, its highlight in view: the rasterizer
    is the reference within 1e-3 of the peak (the stress suite's interior tolerance), both shading
    with renderer/scene/shading.py's mapping. 1.5, outside UsdPreviewSurface's 0..1 (which the
    loaders reject, a Scene built in Python does not), shades as metallic 1 on both sides."""
    from renderer.frame_loop import Renderer, RenderSettings
    from renderer.scene.shading import surface_terms

    cam = camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    mat = Material("metal", diffuse_color=Track.constant((0.9, 0.6, 0.2)), metallic=Track.constant(metallic),
                   roughness=Track.constant(0.35))
    light = point((0.2, 1.2, 0.9), intensity=Track.constant(20.0), specular=Track.constant(0.8))
    sc = scene([quad(40.0)], [light], cam, materials=[mat])
    r = Renderer(sc, RenderSettings(width=W, height=H), ctx=gl_ctx)
    image = r.frame(1.0)
    r.release()
    ref = render(sc, 1.0, W, H)
    peak = float(np.max(ref.beauty[..., :3]))
    assert np.max(np.abs(image[..., :3] - ref.beauty[..., :3])) <= 1e-3 * peak
    k_d, k_s, _ = surface_terms(material_state(mat, 1.0))
    assert np.all(k_d >= 0.0) and np.allclose(k_s, 0.04 + (np.array([0.9, 0.6, 0.2]) - 0.04) * min(metallic, 1.0))
    assert peak > 2.0 * float(np.median(ref.beauty[..., :3]))  # the highlight is in view
