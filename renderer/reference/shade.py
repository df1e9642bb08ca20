"""The shading model of docs/radiometry.md, evaluated per pixel in float64 with exact visibility.

This is the ground truth the rasterizer is measured against: the same emission
(renderer/scene/radiometry.py), the same UsdPreviewSurface mapping and lobes, but primary
visibility and shadows from ray casting instead of depth buffers and shadow maps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..lighting import ies
from ..scene.frame import LightState
from ..scene.model import DISK, DISTANT, DOME, PHONG, RECT, Scene, in_collection
from ..scene.radiometry import shaded_as_area
from ..scene.shading import surface_terms
from .area import AREA_SAMPLES, area_light
from .lobes import cone_factor, specular_lobe
from .raycast import Hits, RayScene


def dome_irradiance(light: LightState, normals: np.ndarray) -> np.ndarray:
    """Irradiance from a DomeLight at ``normals`` (unoccluded): brute-force integration of its
    whole lat-long map (the sun included) when it has one, else its SH coefficients exactly."""
    from ..lighting import sh
    from ..lighting.envmap import read_environment
    from ..lighting.environment import pole_rotation

    m = light.transform[:3, :3]
    u, _, vt = np.linalg.svd(m)
    rotation = u @ vt @ pole_rotation(light.dome.pole_axis, light.dome.stage_up)
    local = normals @ rotation  # R^T n: the normal in the map's own frame
    if light.dome.texture is not None:
        e = sh.brute_force_irradiance(read_environment(light.dome.texture, light.dome.texture_format).latlong, local)
    else:
        e = sh.irradiance(light.dome.radiance_sh, local)
    return e * light.emission.rgb[None, :]


@dataclass
class Reference:
    """One exactly rendered image: ``beauty`` (H, W, 4) float32 scene-linear RGBA (background 0)
    and, per delta light path, ``visibility`` (H, W) float32: 1 lit, 0 shadowed (fractions only
    inside a ``shadow:falloff`` zone), NaN where no surface is hit or the light cannot reach the
    surface at all (facing away, outside its cone, behind a rect/disk emitter, not in its collection:lightLink)."""

    beauty: np.ndarray
    visibility: dict[str, np.ndarray]
    hits: Hits


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _axis(transform: np.ndarray, column: int, sign: float) -> np.ndarray:
    v = sign * np.asarray(transform, dtype=np.float64)[:3, column]
    return v / np.linalg.norm(v)


def _incidence(light: LightState, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(unit direction to the light, distance, J-to-irradiance factor) per point: 1 for distant
    lights, cone * focus * [cos(theta_e) for rect/disk] * [IES profile] / d^2 for the point-like ones."""
    if light.kind == DISTANT:
        ld = np.broadcast_to(_axis(light.transform, 2, 1.0), p.shape)
        return ld, np.full(len(p), np.inf), np.ones(len(p))
    to = light.transform[:3, 3] - p
    dist = np.linalg.norm(to, axis=1)
    safe = np.where(dist > 0.0, dist, 1.0)
    ld = to / safe[:, None]
    cos_e = -(ld @ _axis(light.transform, 2, -1.0))
    factor = cone_factor(light, cos_e) / (safe * safe)
    if light.kind in (RECT, DISK):
        factor = factor * np.maximum(cos_e, 0.0)
    if light.ies is not None:
        axis, x, y = ies.light_frame(light.transform)
        factor = factor * ies.evaluate(light.ies.table(), -(ld @ axis), -(ld @ x), -(ld @ y))
    return ld, dist, np.where(dist > 0.0, factor, 0.0)


def _visibility(rays: RayScene, light: LightState, hits: Hits, ld: np.ndarray, dist: np.ndarray,
                live: np.ndarray) -> np.ndarray:
    """Shadow-ray visibility of ``light`` at the hits selected by ``live``, with UsdLux
    ``shadow:distance`` (occluders farther are ignored) and ``shadow:falloff``, the size of the
    falloff zone within that distance (UsdLux: "fades from full shadow at the beginning of the
    falloff zone, to no shadow at the maximum shadow distance"; it cannot exceed the distance): an
    occluder at x casts full shadow up to distance - falloff, then strength
    ((distance - x) / falloff)^falloffGamma, none from distance on."""
    shadow = light.shadow
    if shadow is None or not shadow.enabled:
        return np.ones(len(live))
    rays = rays.linked(shadow.shadow_link)
    args = (hits.position[live], ld[live])
    normals = dict(normals=hits.geometric_normal[live], scale=hits.scale[live])
    reach, zone = shadow.distance, min(shadow.falloff, shadow.distance)
    tmax = np.minimum(dist[live], reach) if reach > 0.0 else dist[live]
    if reach > 0.0 and zone > 0.0:
        x = rays.occluder_distance(*args, tmax, **normals)
        ramp = np.clip((reach - x) / zone, 0.0, 1.0)
        return 1.0 - np.where(ramp > 0.0, ramp, 1.0) ** shadow.falloff_gamma * (ramp > 0.0)
    return np.where(rays.occluded(*args, tmax, **normals), 0.0, 1.0)


def render(scene: Scene, t: float, width: int, height: int, camera: str | None = None, *,
           rays: RayScene | None = None, cull_back_faces: bool = True, area_samples: int = AREA_SAMPLES) -> Reference:
    """Exact beauty and per-light visibility of ``scene`` at time ``t`` through ``camera``
    (a prim path; the first camera when None). Pass ``rays`` to reuse a built RayScene of the
    same time. Double-sided surfaces face the viewer; the back of a single-sided one is culled
    like the rasterizer does, or with ``cull_back_faces=False`` shaded with its own normal.
    Area lights are integrated with ``area_samples`` stratified samples of their surface per pixel
    (renderer/reference/area.py); their visibility is the lit fraction of the diffuse irradiance."""
    rays = rays or RayScene(scene, t)
    state = rays.state
    wanted = scene.camera(camera)
    cam = state.cameras[next(i for i, c in enumerate(scene.cameras) if c is wanted)]
    hits = rays.primary(cam, width, height, cull_back_faces=cull_back_faces)
    p, n = hits.position, hits.normal.copy()
    view = hits.eye - p
    view /= np.maximum(np.linalg.norm(view, axis=1, keepdims=True), 1e-300)

    terms = [surface_terms(m) for m in state.materials]
    mat = np.array([inst.material for inst in state.instances], dtype=np.int64)[hits.instance]
    k_d = np.array([k for k, _, _ in terms])[mat]
    k_s = np.array([k for _, k, _ in terms])[mat]
    expo = np.array([e for _, _, e in terms])[mat]
    two_sided = np.array([inst.double_sided for inst in state.instances], dtype=bool)[hits.instance]
    n[two_sided & (_dot(hits.geometric_normal, view) < 0.0)] *= -1.0

    ambient = np.asarray(state.ambient, dtype=np.float64).copy()
    rgb = np.array([np.asarray(m.emissive_color, dtype=np.float64) for m in state.materials])[mat]
    visibility: dict[str, np.ndarray] = {}
    environment = np.zeros((len(p), 3))
    for light in state.lights:
        if light.kind == DOME:
            if light.visible and light.dome is not None and light.dome.radiance_sh is not None:
                environment += dome_irradiance(light, n) * light.diffuse
            elif light.visible:
                ambient += light.emission.rgb * light.diffuse
            continue
        if light.extracted_from is not None:
            continue  # its energy is in the dome's full map, integrated exactly above
        vis = np.full(len(p), np.nan)
        lit_by = np.array([in_collection(light.light_link, inst.path) for inst in state.instances],
                          dtype=bool)[hits.instance]  # collection:lightLink
        if light.visible and shaded_as_area(light.kind, light.treat_as_point) and light.emission.projected_area > 0:
            lit, area_vis = area_light(rays, light, hits, n, view, k_d, k_s, expo, scene.specular_model == PHONG,
                                       area_samples)
            rgb[lit_by] += lit[lit_by]
            vis[lit_by] = area_vis[lit_by]
        elif light.visible:
            ld, dist, factor = _incidence(light, p)
            cos_n = _dot(n, ld)
            live = np.flatnonzero((cos_n > 0.0) & (factor > 0.0) & lit_by)
            vis[live] = _visibility(rays, light, hits, ld, dist, live)
            lobe = specular_lobe(scene.specular_model == PHONG, n[live], ld[live], view[live], expo[live])
            irradiance = light.emission.rgb * factor[live, None]
            lit = irradiance * (light.diffuse * k_d[live] / math.pi * cos_n[live, None]
                                + light.specular * k_s[live] * lobe[:, None])
            shade = vis[live, None] + (1.0 - vis[live, None]) * np.asarray(light.shadow.color, dtype=np.float64)
            rgb[live] += lit * shade
        visibility[light.path] = _image(hits, vis[:, None], np.nan)[..., 0]
    rgb += k_d * ambient + k_d * environment / math.pi
    rgb *= cam.exposure_scale()  # the camera's exposure (UsdGeomCamera), as the main pass applies it
    beauty = _image(hits, np.concatenate([rgb, np.ones((len(p), 1))], axis=1), 0.0)
    return Reference(beauty, visibility, hits)


def _image(hits: Hits, values: np.ndarray, background: float) -> np.ndarray:
    """Scatter per-hit values (N, C) into an (H, W, C) float32 image."""
    out = np.full((hits.height * hits.width, values.shape[1]), background, dtype=np.float32)
    out[hits.pixels] = values
    return out.reshape(hits.height, hits.width, values.shape[1])
