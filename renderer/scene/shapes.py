"""Tessellated primitive shapes with UsdGeom's default sizes and axes (pure numpy).

Both loaders turn implicit prims (UsdGeom Sphere, Cube, Cylinder, Cone, Capsule, Plane) and JSON
``shape`` meshes into triangles here, so the two paths give the same vertices. Every shape is
centred on the origin, has outward unit normals, counter-clockwise front faces (right-handed) and no
degenerate triangles. ``axis`` is the shape's long axis ("X", "Y" or "Z", USD's default "Z"); for a
plane it is the normal.
"""
from __future__ import annotations

import math

import numpy as np

from .model import Mesh

AXES = ("X", "Y", "Z")


def _to_axis(v: np.ndarray, axis: str) -> np.ndarray:
    """Map vectors built along +Z onto ``axis`` with a cyclic permutation (a rotation, so windings
    and outward normals survive)."""
    if axis not in AXES:
        raise ValueError(f"axis must be one of {', '.join(AXES)}, not {axis!r}")
    shift = {"Z": 0, "X": 1, "Y": 2}[axis]
    return np.roll(v, shift, axis=-1)


def _mesh(name: str, points: np.ndarray, normals: np.ndarray, triangles: np.ndarray, axis: str = "Z") -> Mesh:
    return Mesh(name=name, points=_to_axis(np.asarray(points, dtype=np.float64), axis),
                normals=_to_axis(np.asarray(normals, dtype=np.float64), axis),
                triangles=np.asarray(triangles, dtype=np.int32).reshape(-1, 3))


def _ring_strip(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Triangles joining two rings of vertex indices (same length, counter-clockwise seen from +Z,
    ``upper`` further along +Z); faces point away from the axis."""
    nxt_l, nxt_u = np.roll(lower, -1), np.roll(upper, -1)
    return np.concatenate([np.stack([lower, nxt_l, nxt_u], axis=1), np.stack([lower, nxt_u, upper], axis=1)])


def _fan(centre: int, ring: np.ndarray, facing_up: bool) -> np.ndarray:
    nxt = np.roll(ring, -1)
    c = np.full_like(ring, centre)
    return np.stack([c, ring, nxt], axis=1) if facing_up else np.stack([c, nxt, ring], axis=1)


def _circle(segments: int) -> tuple[np.ndarray, np.ndarray]:
    phi = np.arange(segments) * (2.0 * math.pi / segments)
    return np.cos(phi), np.sin(phi)


def _check(segments: int, minimum: int = 3) -> None:
    if segments < minimum:
        raise ValueError(f"need at least {minimum} segments, got {segments}")


def _latitude_body(radius: float, segments: int, rings: int, half_height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV sphere with poles on the Z axis whose two hemispheres are pulled ``half_height`` apart
    along Z (0 gives a sphere, > 0 a capsule whose equator becomes a cylinder)."""
    _check(segments)
    if rings < 2:
        raise ValueError(f"need at least 2 rings, got {rings}")
    cos_phi, sin_phi = _circle(segments)
    points, normals, ring_index = [np.array([[0.0, 0.0, radius + half_height]])], [np.array([[0.0, 0.0, 1.0]])], []
    count = 1
    # Latitudes from the north pole down; with a capsule, the equator appears twice (top and bottom).
    lat = [(k * math.pi / rings, 2 * k) for k in range(1, rings)]
    if half_height > 0.0:
        equator = [] if rings % 2 == 0 else [(math.pi / 2, rings)]
        thetas = ([(t, 1.0) for t, k2 in lat if k2 <= rings] + [(t, 1.0) for t, _ in equator]
                  + [(t, -1.0) for t, _ in equator] + [(t, -1.0) for t, k2 in lat if k2 >= rings])
    else:
        thetas = [(t, 1.0) for t, _ in lat]
    for theta, side in thetas:
        n = np.stack([math.sin(theta) * cos_phi, math.sin(theta) * sin_phi,
                      np.full(segments, math.cos(theta))], axis=1)
        p = n * radius
        p[:, 2] += side * half_height
        points.append(p)
        normals.append(n)
        ring_index.append(np.arange(count, count + segments))
        count += segments
    points.append(np.array([[0.0, 0.0, -radius - half_height]]))
    normals.append(np.array([[0.0, 0.0, -1.0]]))
    south = count
    tris = [_fan(0, ring_index[0], True)]
    for upper, lower in zip(ring_index[:-1], ring_index[1:]):
        tris.append(_ring_strip(lower, upper))
    tris.append(_fan(south, ring_index[-1], False))
    return np.concatenate(points), np.concatenate(normals), np.concatenate(tris)


def sphere(radius: float = 1.0, segments: int = 64, rings: int = 32, *, name: str = "sphere") -> Mesh:
    """UsdGeomSphere (default radius 1): a UV sphere, ``rings`` latitude bands, poles on +-Z."""
    points, normals, tris = _latitude_body(radius, segments, rings, 0.0)
    return _mesh(name, points, normals, tris)


def capsule(radius: float = 0.5, height: float = 1.0, axis: str = "Z", segments: int = 64, rings: int = 32,
            *, name: str = "capsule") -> Mesh:
    """UsdGeomCapsule (radius 0.5, height 1, axis Z): ``height`` is the cylinder between the two
    hemispherical caps, so the full length is height + 2 radius."""
    points, normals, tris = _latitude_body(radius, segments, rings, height / 2.0)
    return _mesh(name, points, normals, tris, axis)


def cube(size: float = 2.0, *, name: str = "cube") -> Mesh:
    """UsdGeomCube (default size 2): edge length ``size``, four vertices per face for flat normals."""
    h = size / 2.0
    points, normals, tris = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)  # (u, v, n) right-handed: counter-clockwise seen from outside
            base = len(points)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                points.append(h * (n + a * u + b * v))
                normals.append(n)
            tris += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Mesh(name=name, points=np.array(points), normals=np.array(normals),
                triangles=np.array(tris, dtype=np.int32))


def _side_normals(cos_phi: np.ndarray, sin_phi: np.ndarray, height: float, narrowing: float) -> np.ndarray:
    """Unit side normals of a cone or cylinder, tilted towards +Z by ``narrowing`` (bottom radius
    minus top) over ``height``: (h cos, h sin, dr) / hypot(h, dr), finite however flat or tall."""
    length = math.hypot(height, narrowing)
    return np.stack([cos_phi * (height / length), sin_phi * (height / length),
                     np.full(len(cos_phi), narrowing / length)], axis=1)


def _capped(radius_bottom: float, radius_top: float, height: float, axis: str, segments: int,
            name: str) -> Mesh:
    """Cylinder (equal radii) or cone (top radius 0) along Z, from -height/2 to +height/2, with
    separate vertices for the side and the caps so the rim stays sharp."""
    _check(segments)
    cos_phi, sin_phi = _circle(segments)
    h = height / 2.0
    side_n = _side_normals(cos_phi, sin_phi, height, radius_bottom - radius_top)
    rim = np.stack([cos_phi, sin_phi, np.zeros(segments)], axis=1)
    bottom = rim * radius_bottom + [0.0, 0.0, -h]
    points, normals, tris = [bottom], [side_n], []
    lower = np.arange(segments)
    if radius_top > 0.0:
        points.append(rim * radius_top + [0.0, 0.0, h])
        normals.append(side_n)
        tris.append(_ring_strip(lower, lower + segments))
        count = 2 * segments
    else:
        # One apex vertex per segment, with the side normal half-way round it.
        half = (2.0 * math.pi / segments) * (np.arange(segments) + 0.5)
        apex_n = _side_normals(np.cos(half), np.sin(half), height, radius_bottom - radius_top)
        points.append(np.tile([0.0, 0.0, h], (segments, 1)))
        normals.append(apex_n)
        apex = np.arange(segments, 2 * segments)
        tris.append(np.stack([lower, np.roll(lower, -1), apex], axis=1))
        count = 2 * segments
    caps = [(-h, radius_bottom, False)] + ([(h, radius_top, True)] if radius_top > 0.0 else [])
    for z, r, up in caps:
        points.append(np.vstack([rim * r + [0.0, 0.0, z], [[0.0, 0.0, z]]]))
        normals.append(np.tile([0.0, 0.0, 1.0 if up else -1.0], (segments + 1, 1)))
        tris.append(_fan(count + segments, np.arange(count, count + segments), up))
        count += segments + 1
    return _mesh(name, np.concatenate(points), np.concatenate(normals), np.concatenate(tris), axis)


def cylinder(radius: float = 1.0, height: float = 2.0, axis: str = "Z", segments: int = 64, *,
             name: str = "cylinder") -> Mesh:
    """UsdGeomCylinder (radius 1, height 2, axis Z), capped at both ends."""
    return _capped(radius, radius, height, axis, segments, name)


def cone(radius: float = 1.0, height: float = 2.0, axis: str = "Z", segments: int = 64, *,
         name: str = "cone") -> Mesh:
    """UsdGeomCone (radius 1, height 2, axis Z): base at -height/2, apex at +height/2."""
    return _capped(radius, 0.0, height, axis, segments, name)


def plane(width: float = 2.0, length: float = 2.0, axis: str = "Z", *, name: str = "plane") -> Mesh:
    """UsdGeomPlane (width 2, length 2, axis Z): one quad facing +axis. As in USD, ``width`` runs
    along X (Z when axis is X) and ``length`` along Y (Z when axis is Y)."""
    if axis not in AXES:
        raise ValueError(f"axis must be one of {', '.join(AXES)}, not {axis!r}")
    normal = np.eye(3)[AXES.index(axis)]
    u_axis, v_axis = np.eye(3)[2 if axis == "X" else 0], np.eye(3)[2 if axis == "Y" else 1]
    u, v = u_axis * (width / 2.0), v_axis * (length / 2.0)
    points = np.array([-u - v, u - v, u + v, -u + v])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    if np.dot(np.cross(u_axis, v_axis), normal) < 0:  # the winding from the axes: sizes may be huge
        tris = tris[:, [0, 2, 1]]
    return Mesh(name=name, points=points, normals=np.tile(normal, (4, 1)), triangles=tris.astype(np.int32))
