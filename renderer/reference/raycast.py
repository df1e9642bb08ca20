"""Exact ray casting against a Scene at one time code, through Embree (the ``reference`` extra).

Embree intersects in float32; every hit it reports is re-intersected here in float64 against the
same world-space triangle, so positions, distances and normals carry float64 accuracy and only the
choice of triangle comes from Embree. Shadow and hemisphere rays start a small relative distance
off the surface (``OFFSET`` times the size of the coordinates involved) so a surface never shadows
itself through float32 rounding.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ..errors import RenderError, SceneError
from ..scene.camera import vertical_fov
from ..scene.frame import CameraState, frame_state
from ..scene.model import Scene, in_collection

try:
    from embreex import mesh_construction, rtcore_scene
except ImportError:  # pragma: no cover - exercised only where the extra is missing
    mesh_construction = rtcore_scene = None

OFFSET = 1e-5  # relative ray-origin offset, ~170 float32 ulps of the coordinates
_FAR = 1e37  # Embree's "no limit"
_CHUNK = 1 << 20  # rays per Embree call in hemisphere integration (bounds memory)
_LAYERS = 16  # culled back faces a camera ray may pass before it counts as a miss


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0.0, length, 1.0)


@dataclass
class Hits:
    """Primary-ray hits of one image; per-hit arrays are in the order of ``pixels``.

    ``normal`` is the interpolated shading normal in world space (the geometric normal where the
    mesh's normals are zero); ``geometric_normal`` is the unit triangle normal, oriented like the
    mesh's own winding (corrected for mirroring transforms, so it agrees with the authored
    normals). Neither is flipped towards the viewer: that is a shading decision.
    """

    width: int
    height: int
    pixels: np.ndarray  # (N,) flat pixel indices (row 0 is the top of the image)
    position: np.ndarray  # (N, 3) float64 world space
    normal: np.ndarray  # (N, 3)
    geometric_normal: np.ndarray  # (N, 3)
    instance: np.ndarray  # (N,) index into Scene.instances
    depth: np.ndarray  # (N,) camera-space depth along -Z (metres)
    scale: np.ndarray  # (N,) coordinate size of the hit triangle, sets shadow-ray offsets
    eye: np.ndarray  # (3,) camera position


class RayScene:
    """All visible instances of ``scene`` at time ``t``, flattened to world-space triangles.

    Two Embree scenes are kept: every visible instance (for camera rays) and the visible
    instances that cast shadows (for shadow and hemisphere rays).
    """

    def __init__(self, scene: Scene, t: float) -> None:
        if rtcore_scene is None:
            raise RenderError("the exact reference needs Embree, which is not installed",
                              hint="pip install 'luces[reference]' (the embreex package)")
        self.scene = scene
        self.state = frame_state(scene, t)
        verts, norms, tris, owner, flip = [], [], [], [], []
        base = 0
        for index, inst in enumerate(self.state.instances):
            if not inst.visible:
                continue
            mesh = scene.meshes[inst.mesh]
            m = inst.transform
            linear = m[:3, :3]
            det = float(np.linalg.det(linear))
            if det == 0.0 or not math.isfinite(det):  # as the rasterizer: nothing to hit
                continue
            verts.append(np.asarray(mesh.points, dtype=np.float64) @ linear.T + m[:3, 3])
            norms.append(_unit(np.asarray(mesh.normals, dtype=np.float64) @ np.linalg.inv(linear)))
            tris.append(np.asarray(mesh.triangles, dtype=np.int64) + base)
            owner.append(np.full(len(mesh.triangles), index, dtype=np.int64))
            flip.append(np.full(len(mesh.triangles), math.copysign(1.0, det)))
            base += len(mesh.points)
        self.vertices = np.concatenate(verts) if verts else np.zeros((0, 3))
        self.normals = np.concatenate(norms) if norms else np.zeros((0, 3))
        self.triangles = np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64)
        self.triangle_instance = np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64)
        self._winding = np.concatenate(flip) if flip else np.zeros(0)
        self._triangle_scale = np.max(np.abs(self.vertices[self.triangles]), axis=(1, 2)) \
            if len(self.triangles) else np.zeros(0)
        self._extent = float(np.max(self._triangle_scale, initial=0.0))
        one_sided = np.array([not i.double_sided for i in scene.instances], dtype=bool)
        self._single_sided = one_sided[self.triangle_instance]
        casts = np.array([bool(i.cast_shadows) for i in scene.instances], dtype=bool)
        self._camera_ids = np.arange(len(self.triangles))
        self._caster_ids = np.flatnonzero(casts[self.triangle_instance])
        self._camera = self._embree(self._camera_ids)
        self._casters = (self._camera if len(self._caster_ids) == len(self._camera_ids)
                         else self._embree(self._caster_ids))
        self._casts = casts
        self._linked: dict[tuple, tuple] = {}

    def linked(self, link: tuple | None) -> "RayScene":
        """This scene seen by a light with ``collection:shadowLink`` ``link``: only the casters
        the link includes occlude (a view sharing the camera geometry)."""
        if link is None:
            return self
        if link not in self._linked:
            paths = [inst.path for inst in self.scene.instances]
            allowed = np.array([c and in_collection(link, p) for c, p in zip(self._casts, paths)], dtype=bool)
            ids = np.flatnonzero(allowed[self.triangle_instance])
            self._linked[link] = (ids, self._embree(ids))
        view = copy.copy(self)
        view._caster_ids, view._casters = self._linked[link]
        return view

    def _embree(self, ids: np.ndarray):
        if len(ids) == 0:
            return None
        scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(scene, self.vertices.astype(np.float32),
                                       self.triangles[ids].astype(np.int32))
        return scene

    # -- camera rays -------------------------------------------------------------------------

    def primary(self, camera: CameraState, width: int, height: int, *, cull_back_faces: bool = True) -> Hits:
        """Nearest hit through each pixel centre of a pinhole camera, clipped to near/far like
        the rasterizer (the camera looks down its -Z; vertical FOV as in renderer/scene/camera.py).

        With ``cull_back_faces`` (the rasterizer's GL state), rays pass through the back of
        single-sided instances, as they do for up to ``_LAYERS`` such faces in a row.
        """
        if width <= 0 or height <= 0:
            raise RenderError(f"image size {width}x{height} is empty", hint="give a positive width and height")
        if camera.focal_length <= 0.0 or camera.vertical_aperture <= 0.0:
            raise SceneError("camera focal length and vertical aperture must be positive", where=camera.path,
                             file=self.scene.source, hint=f"focal length {camera.focal_length}, "
                             f"vertical aperture {camera.vertical_aperture}")
        aspect = width / height
        tan_y = math.tan(vertical_fov(camera, aspect) / 2.0)
        x = ((np.arange(width) + 0.5) * (2.0 / width) - 1.0) * tan_y * aspect
        y = (1.0 - (np.arange(height) + 0.5) * (2.0 / height)) * tan_y
        xx, yy = np.meshgrid(x, y)
        local = np.stack([xx.ravel(), yy.ravel(), -np.ones(xx.size)], axis=1)  # camera-space z = -1
        c2w = camera.transform
        dirs = local @ c2w[:3, :3].T
        eye = c2w[:3, 3].copy()
        near, far = camera.near, camera.far
        origins = eye + near * dirs  # start on the near plane; t then counts depth beyond it
        culled = self._single_sided if cull_back_faces else np.zeros(len(self.triangles), dtype=bool)
        n = len(origins)
        tri, t, bary, ng = np.full(n, -1, dtype=np.int64), np.zeros(n), np.zeros((n, 2)), np.zeros((n, 3))
        start = np.zeros(n)  # how far along its ray each search begins
        todo = np.arange(n)
        for _ in range(_LAYERS):
            found, t32 = self._nearest(self._camera, self._camera_ids, origins[todo] + start[todo, None] * dirs[todo],
                                       dirs[todo], (far - near) - start[todo])
            keep = found >= 0
            todo, found = todo[keep], found[keep]
            t_k, bary_k, ng_k = self._refine(found, origins[todo], dirs[todo], t32[keep] + start[todo])
            back = culled[found] & (np.einsum("ij,ij->i", ng_k, dirs[todo]) > 0.0)
            front = todo[~back]
            tri[front], t[front], bary[front], ng[front] = found[~back], t_k[~back], bary_k[~back], ng_k[~back]
            todo, found = todo[back], found[back]
            start[todo] = t_k[back] + OFFSET * self._triangle_scale[found] / np.linalg.norm(dirs[todo], axis=1)
            if len(todo) == 0:
                break
        hit = np.flatnonzero(tri >= 0)
        tri, t, ng = tri[hit], t[hit], ng[hit]
        position = origins[hit] + t[:, None] * dirs[hit]
        return Hits(width, height, hit, position, self._shading_normal(tri, bary[hit], ng), ng,
                    self.triangle_instance[tri], near + t, self._triangle_scale[tri], eye)

    def _nearest(self, embree, ids: np.ndarray, origins: np.ndarray, dirs: np.ndarray,
                 tmax: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(triangle index or -1, Embree's float32 distance) per ray."""
        if embree is None or len(origins) == 0:
            return np.full(len(origins), -1, dtype=np.int64), np.full(len(origins), np.inf)
        dists = np.minimum(np.broadcast_to(tmax, (len(origins),)), _FAR).astype(np.float32)
        out = embree.run(origins.astype(np.float32), dirs.astype(np.float32), dists=dists, output=1)
        local = out["primID"].astype(np.int64)
        return np.where(local >= 0, ids[np.maximum(local, 0)], -1), out["tfar"].astype(np.float64)

    def _refine(self, tri: np.ndarray, origins: np.ndarray, dirs: np.ndarray,
                t32: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Float64 Moeller-Trumbore against the triangles Embree chose: (t, (u, v), unit Ng)."""
        v0, v1, v2 = (self.vertices[self.triangles[tri, k]] for k in range(3))
        e1, e2 = v1 - v0, v2 - v0
        pvec = np.cross(dirs, e2)
        det = np.einsum("ij,ij->i", e1, pvec)
        ok = np.abs(det) > 0.0
        inv = 1.0 / np.where(ok, det, 1.0)
        tvec = origins - v0
        qvec = np.cross(tvec, e1)
        u = np.einsum("ij,ij->i", tvec, pvec) * inv
        v = np.einsum("ij,ij->i", dirs, qvec) * inv
        t = np.where(ok, np.einsum("ij,ij->i", e2, qvec) * inv, t32)
        ng = _unit(np.cross(e1, e2)) * self._winding[tri, None]
        return t, np.stack([u, v], axis=1), ng

    def _shading_normal(self, tri: np.ndarray, bary: np.ndarray, ng: np.ndarray) -> np.ndarray:
        u, v = bary[:, 0:1], bary[:, 1:2]
        n = ((1.0 - u - v) * self.normals[self.triangles[tri, 0]] + u * self.normals[self.triangles[tri, 1]]
             + v * self.normals[self.triangles[tri, 2]])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.where(length > 1e-12, n / np.where(length > 1e-12, length, 1.0), ng)

    # -- shadow rays -------------------------------------------------------------------------

    def _prepare(self, origins: np.ndarray, directions: np.ndarray, tmax: np.ndarray | float,
                 normals: np.ndarray | None, scale: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(origins, unit directions, tmax) of the rays to cast: with normals, each origin moves
        OFFSET (relative to the size of the coordinates) along its normal to the side the ray
        leaves by; a finite ray is re-aimed at its original end point and shortened by as much."""
        origins = np.asarray(origins, dtype=np.float64)
        directions = _unit(np.asarray(directions, dtype=np.float64))
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (len(origins),))
        if normals is None:
            return origins, directions, tmax
        normals = np.asarray(normals, dtype=np.float64)
        size = np.maximum(np.max(np.abs(origins), axis=1), self._extent if scale is None else scale)
        delta = OFFSET * size
        side = np.where(np.einsum("ij,ij->i", normals, directions) >= 0.0, delta, -delta)
        moved = origins + side[:, None] * normals
        finite = np.isfinite(tmax)
        span = np.where(finite[:, None], origins + directions * np.where(finite, tmax, 0.0)[:, None] - moved,
                        directions)
        length = np.linalg.norm(span, axis=1)
        directions = np.where(finite[:, None], span / np.where(length > 0.0, length, 1.0)[:, None], directions)
        return moved, directions, np.where(finite, length * (1.0 - OFFSET) - delta, tmax)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tmax: np.ndarray | float,
                 normals: np.ndarray | None = None, scale: np.ndarray | None = None) -> np.ndarray:
        """True where a shadow caster lies on the ray within ``tmax`` (along the unit direction).

        With ``normals`` (the geometric normals at the origins), the origins are first offset off
        the surface by OFFSET times the size of the coordinates: the larger of the origin's and
        ``scale`` (the coordinate size of the triangle it lies on; the whole scene's when None, which
        keeps results invariant under scaling the scene). A finite ray is then re-aimed at its
        original end point and shortened by as much, so neither the surface at the start nor one
        touching the light's position counts as an occluder.
        """
        origins, directions, tmax = self._prepare(origins, directions, tmax, normals, scale)
        live = tmax > 0.0
        blocked = np.zeros(len(origins), dtype=bool)
        if self._casters is None or not np.any(live):
            return blocked
        ids = self._casters.run(origins[live].astype(np.float32), directions[live].astype(np.float32),
                                dists=np.minimum(tmax[live], _FAR).astype(np.float32), query="OCCLUDED")
        blocked[live] = ids != -1
        return blocked

    def occluder_distance(self, origins: np.ndarray, directions: np.ndarray, tmax: np.ndarray | float,
                          normals: np.ndarray | None = None, scale: np.ndarray | None = None) -> np.ndarray:
        """Distance from the (unmoved) origin to the nearest shadow caster along each ray, inf
        where there is none within ``tmax``; the search starts offset as in :meth:`occluded`.
        ``shadow:falloff`` needs it."""
        moved, aimed, tmax = self._prepare(origins, directions, tmax, normals, scale)
        out = np.full(len(moved), np.inf)
        live = np.flatnonzero(tmax > 0.0)
        tri, t32 = self._nearest(self._casters, self._caster_ids, moved[live], aimed[live], tmax[live])
        hit = live[tri >= 0]
        # the caster Embree found, re-intersected in float64 along the unmoved ray
        t, _, _ = self._refine(tri[tri >= 0], np.asarray(origins, dtype=np.float64)[hit],
                               _unit(np.asarray(directions, dtype=np.float64))[hit], t32[tri >= 0])
        out[hit] = t
        return out

    # -- hemisphere integration --------------------------------------------------------------

    def hemisphere_integral(self, points: np.ndarray, normals: np.ndarray, directions: np.ndarray,
                            weights: np.ndarray, values: np.ndarray | None = None, *,
                            cosine: bool = True, scale: np.ndarray | None = None) -> np.ndarray:
        """Quadrature of V(w) * [max(N.w, 0) if cosine] * values(w) over the upper hemisphere.

        ``directions`` (S, 3) unit vectors with quadrature ``weights`` (S,) in steradians (e.g.
        :func:`sphere_directions`); ``values`` (S, K) is what is integrated (K = 1 when None, giving
        pi or 2*pi times the unoccluded fraction). With SH basis values this is the shadowed
        diffuse transfer vector of each point. Ray offsets and ``scale`` (P,) as in :meth:`occluded`.
        Returns (P, K).
        """
        points = np.asarray(points, dtype=np.float64)
        normals = _unit(np.asarray(normals, dtype=np.float64))
        directions = np.asarray(directions, dtype=np.float64)
        values = np.ones((len(directions), 1)) if values is None else np.asarray(values, dtype=np.float64)
        out = np.zeros((len(points), values.shape[1]))
        step = max(1, _CHUNK // max(len(directions), 1))
        for lo in range(0, len(points), step):
            p, n = points[lo:lo + step], normals[lo:lo + step]
            cos = n @ directions.T  # (P, S)
            pi, si = np.nonzero(cos > 0.0)
            size = None if scale is None else np.asarray(scale, dtype=np.float64)[lo:lo + step][pi]
            seen = ~self.occluded(p[pi], directions[si], np.inf, n[pi], size)
            weight = np.zeros_like(cos)
            weight[pi[seen], si[seen]] = (cos[pi[seen], si[seen]] if cosine else 1.0) * weights[si[seen]]
            out[lo:lo + step] = weight @ values
        return out


def sphere_directions(count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` near-uniform unit directions on the sphere (Fibonacci lattice) and their equal
    quadrature weights 4*pi/count: deterministic, so precomputed transfer is reproducible."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return dirs, np.full(count, 4.0 * math.pi / count)
