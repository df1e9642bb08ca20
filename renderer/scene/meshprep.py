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


PER = {"constant": "for the prim", "uniform": "one per face", "vertex": "one per point",
       "varying": "one per point", "faceVarying": "one per face corner"}


def primvar_count(interpolation: str, n_points: int, counts: np.ndarray) -> int:
    """How many elements a primvar of this interpolation holds for these faces."""
    return {"vertex": n_points, "varying": n_points, "faceVarying": int(np.sum(counts)),
            "uniform": len(counts)}.get(interpolation, 1)


def flatten_primvar(values: np.ndarray, indices: np.ndarray | None, element_size: int, interpolation: str,
                    width: int, n_points: int, counts: np.ndarray) -> tuple[np.ndarray | None, str | None]:
    """(one ``width``-vector per element, None) of a primvar's authored values, or (None, why it
    cannot be used). ``indices`` (an indexed primvar) pick the values; an element is
    ``element_size`` consecutive values (a float[] with elementSize 3 holds vectors; a vector
    array with elementSize k gives each element k vectors, of which the first is used, as a
    renderer that draws one value per element must)."""
    if interpolation not in PER:
        return None, f"has interpolation {interpolation!r}, not one of {', '.join(PER)}"
    if element_size < 1:
        return None, f"has elementSize {element_size}, not 1 or more"
    values = np.asarray(values, dtype=np.float64)
    values = values.reshape(len(values), -1) if values.ndim else values.reshape(1, 1)
    if indices is not None:
        indices = np.asarray(indices, dtype=np.int64)
        bad = (indices < 0) | (indices >= len(values))
        if np.any(bad):
            return None, f"indices: index {int(indices[np.argmax(bad)])} is outside the {len(values)} values"
        values = values[indices]
    scalars = values.reshape(-1)
    per_element = element_size * values.shape[1]
    expected = primvar_count(interpolation, n_points, counts)
    if per_element % width or len(scalars) != expected * per_element:
        grouped = f" in elements of elementSize {element_size}" if element_size > 1 else ""
        return None, (f"has {len(values)} values{grouped}, but {interpolation} interpolation needs {expected} "
                      f"element{'s' if expected != 1 else ''} ({PER[interpolation]})")
    return scalars.reshape(expected, per_element)[:, :width].copy(), None


def corner_values(values: np.ndarray, interpolation: str, tri_points: np.ndarray, corners: np.ndarray,
                  face: np.ndarray) -> np.ndarray:
    """(triangles, 3, width) values at each triangle corner of a primvar with ``interpolation``
    (``tri_points``: point numbers, ``corners``: face-vertex numbers, ``face``: face of each triangle)."""
    if interpolation in ("vertex", "varying"):
        return values[tri_points]
    if interpolation == "faceVarying":
        return values[corners]
    if interpolation == "uniform":
        return np.repeat(values[face][:, None, :], 3, axis=1)
    return np.broadcast_to(values[0], tri_points.shape + values.shape[1:]).copy()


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
               left_handed: bool = False, smooth: bool = True,
               colors: np.ndarray | None = None, color_interpolation: str = "vertex",
               color_faces: np.ndarray | None = None,
               face_parts: np.ndarray | None = None, part_count: int = 0,
               uvs: np.ndarray | None = None, uv_interpolation: str = "vertex") -> tuple[Mesh, list[str]]:
    """Clean triangle mesh and the repairs made (for warnings).

    ``interpolation`` says how ``normals`` map: "vertex"/"varying" (per point), "faceVarying"
    (per corner), "uniform" (per face) or "constant". Without normals they are computed: smooth
    (area-weighted per point) or flat (per face). ``colors`` (displayColor, mapped by
    ``color_interpolation``) become per-vertex colours on the faces ``color_faces`` selects (all
    when None) and white elsewhere. ``face_parts`` (a part number below ``part_count`` per face:
    GeomSubsets) orders the triangles part by part, and ``Mesh.parts`` says where each part's
    triangles are, so that each can be drawn as one range of the index buffer. ``uvs`` (texture
    coordinates, mapped by ``uv_interpolation``) split vertices where they differ, and give the
    mesh its tangents (``uv_tangents``).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    indices = np.asarray(indices, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    notes: list[str] = []
    if np.any(counts < 3):
        notes.append(f"skipped {int(np.sum(counts < 3))} faces with fewer than 3 vertices")
    needed = primvar_count(interpolation, len(points), counts)
    if normals is not None and len(normals) < needed:
        notes.append(f"{len(normals)} normals are fewer than the {needed} that {interpolation!r} interpolation "
                     f"needs; computing {'smooth' if smooth else 'flat'} normals")
        normals = None
    corners, face = fan_triangulate(counts, indices)
    if left_handed:
        corners = corners[:, [0, 2, 1]]
    if face_parts is not None:
        order = np.argsort(np.asarray(face_parts)[face], kind="stable")
        corners, face = corners[order], face[order]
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
        corner_normals = corner_values(normals, interpolation, tri_points, corners, face)
    corner_normals, ok = _unit(corner_normals)
    if not np.all(ok):
        notes.append(f"repaired {int((~ok).sum())} zero-length normals with face normals")
        corner_normals = np.where(ok[..., None], corner_normals, geo_unit[:, None, :])

    # Weld corners that share a point, a normal (and a colour) into indexed vertices.
    columns = [tri_points.reshape(-1, 1).astype(np.float64), corner_normals.reshape(-1, 3)]
    if colors is not None:
        corner_colors = corner_values(np.asarray(colors, dtype=np.float64).reshape(-1, 3), color_interpolation,
                                      tri_points, corners, face)
        if color_faces is not None:
            corner_colors = np.where(np.asarray(color_faces)[face][:, None, None], corner_colors, 1.0)
        columns.append(corner_colors.reshape(-1, 3))
    if uvs is not None:
        corner_uvs = corner_values(np.asarray(uvs, dtype=np.float64).reshape(-1, 2), uv_interpolation,
                                   tri_points, corners, face)
        columns.append(corner_uvs.reshape(-1, 2))
    unique, inverse = np.unique(np.concatenate(columns, axis=1), axis=0, return_inverse=True)
    parts: tuple[tuple[int, int], ...] = ()
    if face_parts is not None:
        sizes = np.bincount(np.asarray(face_parts)[face], minlength=part_count)
        firsts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        parts = tuple((int(f), int(n)) for f, n in zip(firsts, sizes))
    uv_column = 7 if colors is not None else 4
    mesh = Mesh(name=name, points=points[unique[:, 0].astype(np.int64)], normals=unique[:, 1:4],
                triangles=inverse.reshape(-1, 3).astype(np.int32),
                colors=unique[:, 4:7] if colors is not None else None, parts=parts,
                uvs=unique[:, uv_column:uv_column + 2] if uvs is not None else None)
    if mesh.uvs is not None:
        mesh.tangents = uv_tangents(mesh.points, mesh.normals, mesh.uvs, mesh.triangles)
    return mesh, notes


def uv_tangents(points: np.ndarray, normals: np.ndarray, uvs: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(N, 4) unit tangents along +u, orthogonal to each vertex normal, with the handedness w (+-1)
    that makes bitangent = w * cross(normal, tangent) point along +v: what a tangent-space normal
    map needs. Each triangle's dP/du, dP/dv (from its UV parallelogram) is summed per vertex, then
    Gram-Schmidt against the normal; where the UVs are degenerate any tangent of the normal's plane
    is used (a normal map there has no defined frame)."""
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    t0, t1, t2 = (uvs[triangles[:, k]] for k in range(3))
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = t1 - t0, t2 - t0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    r = np.where(np.abs(det) > 1e-20, 1.0 / np.where(np.abs(det) > 1e-20, det, 1.0), 0.0)[:, None]
    du = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r  # dP/du
    dv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r  # dP/dv
    tan, bit = np.zeros_like(points), np.zeros_like(points)
    for k in range(3):
        np.add.at(tan, triangles[:, k], du)
        np.add.at(bit, triangles[:, k], dv)
    tan -= normals * np.sum(tan * normals, axis=1, keepdims=True)
    tan, ok = _unit(tan)
    # any unit vector of the normal's plane where the UVs give none
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    spare, _ = _unit(np.cross(helper, normals))
    tan = np.where(ok[:, None], tan, spare)
    w = np.where(np.sum(np.cross(normals, tan) * bit, axis=1) < 0.0, -1.0, 1.0)
    return np.hstack([tan, w[:, None]])
