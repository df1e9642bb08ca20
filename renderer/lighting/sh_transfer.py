"""Shadowed SH ("SH diffuse shadowed" of the original design): per-vertex transfer vectors.

For each vertex of a static instance, T_lm = integral of V(w) max(n.w, 0) Y_lm(w) dw, by ray casting
against every static caster (the reference extra's Embree ray caster). Irradiance is then
E = sum_lm T_lm L_lm for any environment L, so a rotating or dimming dome costs nothing more per
frame. Transfer vectors are cached on disk by a hash of the geometry; instances that move are left
out (they keep unshadowed SH) with a message.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import sh
from ..errors import SceneError
from ..scene import Scene

SAMPLES = 1024  # directions per vertex: the Fibonacci lattice of renderer/reference
ORDER = 2


@dataclass
class TransferSet:
    """Transfer vectors per static instance index: (vertices, 18) float32, world-space basis:
    9 for the side the normals face, then 9 for the back side (zeros unless double-sided)."""

    per_instance: dict[int, np.ndarray] = field(default_factory=dict)
    left_out: list[str] = field(default_factory=list)
    computed: int = 0
    cache_hits: int = 0


def cache_dir() -> Path:
    return sh.cache_dir().parent / "transfer"


def _static(scene: Scene, index: int) -> bool:
    inst = scene.instances[index]
    return not inst.transform.is_animated and not inst.visible.is_animated


def _world(scene: Scene, index: int) -> tuple[np.ndarray, np.ndarray]:
    inst = scene.instances[index]
    mesh = scene.meshes[inst.mesh]
    m = np.asarray(inst.transform.at(scene.start), dtype=np.float64)
    points = mesh.points @ m[:3, :3].T + m[:3, 3]
    normals = mesh.normals @ np.linalg.inv(m[:3, :3])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return points, normals


def _key(scene: Scene, statics: list[int]) -> hashlib._Hash:
    digest = hashlib.sha256(f"luces-sh-transfer-v4 {ORDER} {SAMPLES}".encode())
    for i in statics:
        inst = scene.instances[i]
        mesh = scene.meshes[inst.mesh]
        digest.update(np.asarray(inst.transform.at(scene.start), dtype=np.float64).tobytes())
        digest.update(mesh.points.tobytes())
        digest.update(mesh.normals.tobytes())
        digest.update(mesh.triangles.tobytes())
        digest.update(bytes([inst.cast_shadows, inst.double_sided]))
    return digest


def compute_transfer(scene: Scene) -> TransferSet:
    """Transfer vectors of every static, visible instance (cached by geometry hash)."""
    try:
        from ..reference.raycast import RayScene, sphere_directions
    except ImportError as exc:  # embreex is an optional extra
        raise SceneError("luces:sh:shadowed needs the ray caster of the reference extra",
                         hint="pip install 'luces[reference]' (embreex)") from exc
    result = TransferSet()
    statics = [i for i in range(len(scene.instances)) if _static(scene, i)]
    for i, inst in enumerate(scene.instances):
        if i not in statics:
            result.left_out.append(f"{inst.path}: animated, so it gets unshadowed SH (transfer vectors are "
                                   "precomputed for static geometry only)")
    moving_casters = [i for i in range(len(scene.instances)) if i not in statics and scene.instances[i].cast_shadows]
    if moving_casters:
        result.left_out.append(f"{len(moving_casters)} animated casters do not darken the shadowed SH")
    base = _key(scene, statics)
    rays = None
    directions, weights = sphere_directions(SAMPLES)
    basis = sh.basis(directions, ORDER)
    folder = cache_dir()
    for i in statics:
        digest = base.copy()
        digest.update(f"instance {i}".encode())
        path = folder / f"{digest.hexdigest()}.npy"
        try:
            cached = np.load(path, allow_pickle=False)
            if cached.shape == (len(scene.meshes[scene.instances[i].mesh].points), 2 * sh.count(ORDER)):
                result.per_instance[i] = cached.astype(np.float32)
                result.cache_hits += 1
                continue
        except (OSError, ValueError):
            pass
        if rays is None:
            rays = RayScene(_statics_only(scene, statics), scene.start)
        points, normals = _world(scene, i)
        points = _inset(points, scene.meshes[scene.instances[i].mesh].triangles)
        front = _integrate(rays, points, normals, directions, weights, basis)
        back = _integrate(rays, points, -normals, directions, weights, basis) \
            if scene.instances[i].double_sided else np.zeros_like(front)
        transfer = np.hstack([front, back]).astype(np.float32)
        result.per_instance[i] = transfer
        result.computed += 1
        _save(path, transfer)
    return result


def _inset(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Each vertex moved 1% of the way towards the mean centroid of its triangles.

    Vertices sit on edges and corners, where a ray starting exactly on the neighbouring face's
    plane hits it at t = 0 whichever way it goes; a start just inside the vertex's own faces sees
    the neighbours as the walls they are.
    """
    centroids = points[triangles].mean(axis=1)
    acc = np.zeros_like(points)
    n = np.zeros(len(points))
    for j in range(3):
        np.add.at(acc, triangles[:, j], centroids)
        np.add.at(n, triangles[:, j], 1.0)
    towards = np.where(n[:, None] > 0, acc / np.maximum(n, 1.0)[:, None] - points, 0.0)
    return points + 0.01 * towards


def _integrate(rays, points: np.ndarray, normals: np.ndarray, directions: np.ndarray, weights: np.ndarray,
               basis: np.ndarray) -> np.ndarray:
    """sum over directions of V(w) max(n.w, 0) Y(w) dw for each (inset) point."""
    out = np.zeros((len(points), basis.shape[1]))
    step = max(1, (1 << 18) // len(directions))
    for lo in range(0, len(points), step):
        p, n = points[lo:lo + step], normals[lo:lo + step]
        cos = n @ directions.T
        pi, si = np.nonzero(cos > 0.0)
        seen = ~rays.occluded(p[pi], directions[si], np.inf, n[pi])
        weight = np.zeros_like(cos)
        weight[pi[seen], si[seen]] = cos[pi[seen], si[seen]] * weights[si[seen]]
        out[lo:lo + step] = weight @ basis
    return out


def _statics_only(scene: Scene, statics: list[int]) -> Scene:
    from dataclasses import replace

    return replace(scene, instances=[scene.instances[i] for i in statics])


def _save(path: Path, array: np.ndarray) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npy.tmp")
        with os.fdopen(fd, "wb") as handle:
            np.save(handle, array)
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only cache only costs recomputation
