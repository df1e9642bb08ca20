"""Polygon soup to clean indexed triangles: fan triangulation, normals, repair of bad input.

Both loaders hand polygons here so every Mesh in a Scene is triangles with one unit normal per
vertex and no degenerate faces, whatever the file held.
"""
from __future__ import annotations

import numpy as np

from .model import Mesh

_EPS_AREA = 1e-20


FLOAT32_MAX = float(np.finfo(np.float32).max)


def fits_float32(points: np.ndarray) -> bool:
    """Whether every coordinate survives the upload as float32 (past 3.4e38 it turns inf, and the
    frame NaN): loaders refuse such geometry with the prim or JSON pointer that made it."""
    return bool(np.all(np.abs(points) <= FLOAT32_MAX))


def topology_problem(n_points: int, counts: np.ndarray, indices: np.ndarray) -> str | None:
    """Why faceVertexCounts / faceVertexIndices cannot describe faces of ``n_points`` points, or
    None: the caller skips such a mesh with a warning."""
    if np.any(counts < 0):
        return f"faceVertexCounts holds a negative count ({int(counts.min())})"
    if int(counts.sum()) != len(indices):
        return f"faceVertexCounts add up to {int(counts.sum())}, but there are {len(indices)} faceVertexIndices"
    bad = (indices < 0) | (indices >= n_points)
    if np.any(bad):
        return f"faceVertexIndices: index {int(indices[np.argmax(bad)])} is outside the {n_points} points"
    return None


def expected_normals(interpolation: str, n_points: int, counts: np.ndarray) -> int:
    """How many normals an interpolation needs for these faces."""
    return {"vertex": n_points, "varying": n_points, "faceVarying": int(np.sum(counts)),
            "uniform": len(counts)}.get(interpolation, 1)


def fan_triangulate(counts: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(triangles as corner numbers into ``indices``, face number of each triangle)."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tris = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tris)
    k = np.arange(int(n_tris.sum())) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    first = starts[face]
    corners = np.stack([first, first + k + 1, first + k + 2], axis=1)
    return corners, face


def face_normals(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Unnormalised (area-weighted) normals of triangles given as point indices."""
    p0, p1, p2 = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    return np.cross(p1 - p0, p2 - p0)


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = length[..., 0] > 1e-12
    return np.where(length > 1e-12, v / np.where(length > 1e-12, length, 1.0), 0.0), ok


def build_mesh(name: str, points: np.ndarray, counts: np.ndarray, indices: np.ndarray, *,
               normals: np.ndarray | None = None, interpolation: str = "vertex",
               left_handed: bool = False, smooth: bool = True) -> tuple[Mesh, list[str]]:
    """Clean triangle mesh and the repairs made (for warnings).

    ``interpolation`` says how ``normals`` map: "vertex"/"varying" (per point), "faceVarying"
    (per corner), "uniform" (per face) or "constant". Without normals they are computed: smooth
    (area-weighted per point) or flat (per face).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    indices = np.asarray(indices, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    notes: list[str] = []
    if np.any(counts < 3):
        notes.append(f"skipped {int(np.sum(counts < 3))} faces with fewer than 3 vertices")
    if normals is not None and len(normals) < expected_normals(interpolation, len(points), counts):
        notes.append(f"{len(normals)} normals are fewer than the {expected_normals(interpolation, len(points), counts)} "
                     f"that {interpolation!r} interpolation needs; computing {'smooth' if smooth else 'flat'} normals")
        normals = None
    corners, face = fan_triangulate(counts, indices)
    if left_handed:
        corners = corners[:, [0, 2, 1]]
    tri_points = indices[corners]
    geo = face_normals(points, tri_points)
    area_ok = np.linalg.norm(geo, axis=1) > _EPS_AREA
    if not np.all(area_ok):
        notes.append(f"dropped {int((~area_ok).sum())} degenerate (zero-area) triangles")
        corners, face, tri_points, geo = corners[area_ok], face[area_ok], tri_points[area_ok], geo[area_ok]
    geo_unit, _ = _unit(geo)

    if normals is None or len(normals) == 0:
        if smooth:
            acc = np.zeros_like(points)
            for j in range(3):
                np.add.at(acc, tri_points[:, j], geo)
            corner_normals = acc[tri_points]
        else:
            corner_normals = np.repeat(geo_unit[:, None, :], 3, axis=1)
    else:
        normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        if interpolation in ("vertex", "varying"):
            corner_normals = normals[tri_points]
        elif interpolation == "faceVarying":
            corner_normals = normals[corners]
        elif interpolation == "uniform":
            corner_normals = np.repeat(normals[face][:, None, :], 3, axis=1)
        else:
            corner_normals = np.broadcast_to(normals[0], tri_points.shape + (3,)).copy()
    corner_normals, ok = _unit(corner_normals)
    if not np.all(ok):
        notes.append(f"repaired {int((~ok).sum())} zero-length normals with face normals")
        corner_normals = np.where(ok[..., None], corner_normals, geo_unit[:, None, :])

    # Weld corners that share a point and a normal into indexed vertices.
    keys = np.concatenate([tri_points.reshape(-1, 1).astype(np.float64), corner_normals.reshape(-1, 3)], axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    vertex_points = points[unique[:, 0].astype(np.int64)]
    mesh = Mesh(name=name, points=vertex_points, normals=unique[:, 1:],
                triangles=inverse.reshape(-1, 3).astype(np.int32))
    return mesh, notes
