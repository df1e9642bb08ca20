"""MeshLightAPI geometry as rect emitters: the faces of an emitting mesh, grouped into a few flat
patches, each shaded as a RectLight of the patch's area (docs/radiometry.md, "Mesh lights").

Why rects: the main pass already integrates a rect exactly (Lambert's polygon formula, horizon
clipped) with its specular lobe and a PCSS shadow, so a mesh light costs what that many rect lights
cost, with no per-triangle loop in the shader. Coplanar triangles (a card's two) make one patch,
exact where the patch is a rectangle; past ``limit`` patches, patches are merged by k-means on
their normals and centres, which keeps the emitted power (each rect has its patch's area) and
moves the emission by at most a patch's size.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.model import Mesh

_PLANE_TOLERANCE = 1e-4  # relative: normals within it and plane offsets within it times the mesh size
_KMEANS_ROUNDS = 12


@dataclass(frozen=True)
class Emitter:
    """One flat patch of an emitting mesh, in the mesh's object space: ``frame`` maps the rect's
    local space (X along ``width``, Y along ``height``, emitting along -Z) to object space."""

    frame: np.ndarray  # (4, 4)
    width: float
    height: float
    area: float  # of the faces it stands for (width * height == area)


def _triangles(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-triangle area, unit normal (oriented by the vertex normals) and centroid."""
    p = mesh.points[mesh.triangles]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(length, 1e-300)[:, None]
    shading = mesh.normals[mesh.triangles].sum(axis=1)
    normal *= np.where(np.einsum("ij,ij->i", normal, shading) < 0.0, -1.0, 1.0)[:, None]
    return 0.5 * length, normal, p.mean(axis=1)


def _facets(normal: np.ndarray, centroid: np.ndarray, size: float) -> np.ndarray:
    """A facet label per triangle: triangles on one plane (same normal and offset) share one."""
    key_n = np.round(normal / _PLANE_TOLERANCE).astype(np.int64)
    key_d = np.round(np.einsum("ij,ij->i", normal, centroid) / (size * _PLANE_TOLERANCE)).astype(np.int64)
    _, labels = np.unique(np.column_stack([key_n, key_d]), axis=0, return_inverse=True)
    return labels.ravel()


def _merge(area: np.ndarray, normal: np.ndarray, centre: np.ndarray, size: float, count: int) -> np.ndarray:
    """A cluster label per facet: area-weighted k-means on (normal, centre / size), seeded by
    farthest-point picks from the largest facet, so the same mesh always merges alike."""
    features = np.column_stack([normal, centre / size])
    seeds = [int(np.argmax(area))]
    gap = np.linalg.norm(features - features[seeds[0]], axis=1)
    while len(seeds) < count:
        seeds.append(int(np.argmax(gap * area)))
        gap = np.minimum(gap, np.linalg.norm(features - features[seeds[-1]], axis=1))
    means = features[seeds]
    for _ in range(_KMEANS_ROUNDS):
        labels = np.argmin(np.linalg.norm(features[:, None] - means[None], axis=2), axis=1)
        for k in range(count):
            members = labels == k
            if np.any(members):
                means[k] = np.average(features[members], axis=0, weights=area[members])
    return np.unique(labels, return_inverse=True)[1].ravel()


def _patch(mesh: Mesh, triangles: np.ndarray, area: np.ndarray, normal: np.ndarray, centroid: np.ndarray
           ) -> Emitter:
    """The rect standing for ``triangles``: at their area-weighted centre, facing their mean
    normal, with the aspect of their extent in that plane and their total area."""
    total = float(area.sum())
    z = np.sum(normal * area[:, None], axis=0)
    z = z / max(float(np.linalg.norm(z)), 1e-300)
    centre = np.sum(centroid * area[:, None], axis=0) / total
    points = mesh.points[np.unique(mesh.triangles[triangles])] - centre
    flat = points - np.outer(points @ z, z)
    _, _, axes = np.linalg.svd(flat, full_matrices=True)
    x = axes[0] - z * float(axes[0] @ z)
    x /= max(float(np.linalg.norm(x)), 1e-300)
    y = np.cross(x, z)  # X x Y = -z: a right-handed frame whose -Z is the normal
    extent = np.array([np.ptp(flat @ x), np.ptp(flat @ y)])
    extent = np.maximum(extent, 1e-6 * max(float(extent.max()), 1e-300))
    stretch = np.sqrt(total / float(extent[0] * extent[1]))
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3] = x, y, -z, centre  # emits along -Z = z
    return Emitter(frame, float(extent[0] * stretch), float(extent[1] * stretch), total)


def mesh_emitters(mesh: Mesh, limit: int) -> tuple[list[Emitter], int]:
    """The mesh's emitters (at most ``limit``) and how many flat facets they stand for (more than
    ``limit``: some were merged, which the loader warns about)."""
    area, normal, centroid = _triangles(mesh)
    live = area > 0.0
    if not np.any(live):
        return [], 0
    index = np.flatnonzero(live)
    area, normal, centroid = area[live], normal[live], centroid[live]
    lo, hi = mesh.bounds
    size = max(float(np.linalg.norm(hi - lo)), 1e-300)
    facet = _facets(normal, centroid, size)
    facets = int(facet.max()) + 1
    label = facet
    if facets > limit:
        f_area = np.bincount(facet, weights=area)
        f_normal = np.column_stack([np.bincount(facet, weights=normal[:, k] * area) for k in range(3)])
        f_normal /= np.maximum(np.linalg.norm(f_normal, axis=1), 1e-300)[:, None]
        f_centre = np.column_stack([np.bincount(facet, weights=centroid[:, k] * area) for k in range(3)])
        f_centre /= f_area[:, None]
        label = _merge(f_area, f_normal, f_centre, size, limit)[facet]
    emitters = [_patch(mesh, index[label == k], area[label == k], normal[label == k], centroid[label == k])
                for k in range(int(label.max()) + 1)]
    return emitters, facets
