"""DomeLights into spherical harmonics: read the texture, cut out the sun, project, once.

Runs after loading (``renderer.load``), so the plan, ``luces inspect`` and the renderer all see
the same lights: an extracted sun becomes an ordinary shadowed DistantLight that turns with the
dome. Projections are cached on disk by content hash (renderer/lighting/sh.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import sh
from pathlib import Path

from .envmap import read_environment
from ..errors import SceneError
from ..limits import FLOAT32_MAX
from ..scene import DISTANT, DOME, Light, Scene, Track
from ..scene.checks import sample_times
from ..scene.frame import LightState, scene_light

# +90 degrees about X: takes the map's pole (+Y of its own frame) to +Z.
_POLE_TO_Z = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


@dataclass
class EnvironmentStats:
    projections: int = 0
    cache_hits: int = 0
    suns: int = 0


def needs_sh(light: Light | LightState) -> bool:
    return light.kind == DOME and light.dome is not None and (
        light.dome.texture is not None or light.dome.coefficients is not None or light.dome.shadowed)


def pole_rotation(pole_axis: str, stage_up: str) -> np.ndarray:
    """Rotation taking the map's own frame (its pole on +Y) to the dome's local frame.

    The dome's transform already holds the loader's Z-up to Y-up turn, so the pole is simply the
    dome's local Y or Z axis ("scene": the stage's up axis).
    """
    axis = stage_up if pole_axis == "scene" else pole_axis
    return _POLE_TO_Z if axis == "Z" else np.eye(3)


def _sun_light(dome: Light, sun: sh.Sun, pole: np.ndarray) -> Light:
    """A DistantLight standing for the extracted sun, following the dome's transform."""
    direction = pole @ sun.direction
    up = np.array([0.0, 1.0, 0.0]) if abs(direction[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, direction)
    x /= np.linalg.norm(x)
    local = np.eye(4)
    local[:3, 0], local[:3, 1], local[:3, 2] = x, np.cross(direction, x), direction
    transform = Track(dome.transform.times, np.asarray(dome.transform.values) @ local,
                      dome.transform.interpolation)
    # The dome's intensity/exposure/colour scale the sun as they scale the map; angle 0 makes the
    # irradiance exact (the sun's size only softens its shadows).
    return replace(dome, path=f"{dome.path}/extractedSun", kind=DISTANT, transform=transform,
                   color=Track(dome.color.times, np.asarray(dome.color.values) * sun.irradiance,
                               dome.color.interpolation),
                   normalize=True, angle=Track.constant(sun.angle), dome=None, extracted_from=dome.path)


def prepare_environment(scene: Scene, stage_up: str = "Y", strict: bool = False) -> EnvironmentStats:
    """Fill ``dome.radiance_sh`` for every DomeLight that needs SH; add extracted suns. A dome whose
    radiance or irradiance, scaled by its inputs, can leave 32-bit float range at any sampled time
    is a SceneError naming it (before the first frame, which would otherwise turn inf or NaN).

    A dome map that is not there is a warning in ``scene.warnings`` and the dome lights with its
    colour and intensity alone (``strict``: a SceneError); a map that is not a 2:1 lat-long is
    resampled to one (renderer/lighting/envmap.py), with a note where its layout was guessed."""
    stats = EnvironmentStats()
    total, domes = np.zeros(3), 0
    for light in list(scene.lights):
        if light.kind == DOME and light.dome is not None and light.dome.coefficients is None:
            _drop_missing_map(scene, light, strict)
        if not needs_sh(light):
            continue
        dome = light.dome
        where = light.path
        dome.stage_up = stage_up
        pole = pole_rotation(dome.pole_axis, stage_up)
        if dome.coefficients is not None:
            coeffs = np.asarray(dome.coefficients, dtype=np.float64)
        elif dome.texture is not None:
            read = read_environment(dome.texture, dome.texture_format, where=where)
            if read.note:
                scene.warnings.append(f"{where}: inputs:texture:file {Path(dome.texture).name}: {read.note}")
            image = read.latlong
            if dome.extract_sun:
                found, image = sh.extract_sun(image)
                scene.lights.append(_sun_light(light, found, pole))
                stats.suns += 1
            before = _cache_size()
            coeffs = sh.project_cached(image, dome.order)
            stats.projections += 1
            stats.cache_hits += int(_cache_size() == before)
        else:  # shadowed SH of a constant dome: L00 of a constant is L * sqrt(4 pi)
            coeffs = np.zeros((sh.count(dome.order), 3))
            coeffs[0] = math.sqrt(4.0 * math.pi)
        dome.radiance_sh = coeffs
        total, domes = total + _peak_radiance(scene, light), domes + 1
        if not np.all(total <= FLOAT32_MAX):
            raise SceneError(f"the dome's SH lighting can reach {float(total.max()):.3g}"
                             + (" (with the domes before it)" if domes > 1 else "") + ", past 32-bit float range "
                             "(3.4e38)",
                             file=scene.source, where=light.path,
                             hint="lower the SH coefficients or the environment map's values, or the dome's "
                                  "inputs:intensity and inputs:exposure")
    scene.environment_stats = stats
    return stats


def _drop_missing_map(scene: Scene, light: Light, strict: bool) -> None:
    """A dome whose map file is not there lights as a constant of its colour and intensity, with a
    warning; under ``strict`` it is a SceneError."""
    texture = light.dome.texture
    if texture is None or Path(texture).is_file():
        return
    if strict:
        raise SceneError(f"dome map {texture} not found", file=scene.source, where=light.path,
                         hint="check inputs:texture:file (relative paths resolve against the layer), or render "
                              "without --strict to light with the dome's colour and intensity alone")
    scene.warnings.append(f"{light.path}: dome map {texture} not found: the dome lights with its colour and "
                          "intensity alone (--strict makes this an error)")
    light.dome.texture = None


def _peak_radiance(scene: Scene, dome: Light) -> np.ndarray:
    """Per channel, the most radiance or irradiance the dome's scaled SH can give at any of its
    sampled times (renderer/lighting/sh.py's bound), inf where that leaves float64 or is NaN."""
    bound = sh.peak_bound(dome.dome.radiance_sh)
    with np.errstate(over="ignore", invalid="ignore"):  # the caller compares the result with a limit
        peaks = [bound * np.abs(s.emission.rgb * s.diffuse)
                 for s in (scene_light(0, dome, t) for t in sample_times(scene, dome))]
    peak = np.max(peaks, axis=0)
    return np.where(np.isnan(peak), np.inf, peak)


def _cache_size() -> int:
    folder = sh.cache_dir()
    return len(list(folder.glob("*.npy"))) if folder.is_dir() else 0


def world_radiance_sh(dome: LightState) -> np.ndarray:
    """Radiance coefficients in world space for one frame: rotated by the dome's transform and
    scaled by its emitted radiance (intensity, exposure, colour, colour temperature) and ``inputs:diffuse``."""
    m = dome.transform[:3, :3]
    u, _, vt = np.linalg.svd(m)
    rotation = u @ vt @ pole_rotation(dome.dome.pole_axis, dome.dome.stage_up)  # no scale
    scale = dome.emission.rgb * dome.diffuse
    return sh.rotate(dome.dome.radiance_sh * scale[None, :], rotation)


def shader_coefficients(irradiance_sh: np.ndarray) -> np.ndarray:
    """(n, 4) float32 for the SHBlock: E_lm times the basis normalisation the shader's
    recurrence leaves out (shaders/include/sh.glsl)."""
    order = sh.order_of(irradiance_sh)
    out = np.zeros((sh.count(order), 4), dtype=np.float32)
    for l in range(order + 1):
        for m in range(-l, l + 1):
            a = abs(m)
            k = math.sqrt((2 * l + 1) / (4 * math.pi) * math.factorial(l - a) / math.factorial(l + a))
            out[l * l + l + m, :3] = irradiance_sh[l * l + l + m] * k * (math.sqrt(2.0) if m else 1.0)
    return out
