"""Writes scenes/shader_ball.usda (run: python scenes/make_shader_ball.py).

A shader ball in the style of USD-WG's StandardShaderBall (usd-wg/assets,
full_assets/StandardShaderBall/layers/environment.usda): a ball on a ringed pedestal, a floor and a
backdrop, lit by large one-sided RectLights with shadows on: four square lights overhead in a
square ("emitterTop") and one at the side facing the ball ("emitterLeft"). As in that asset the
lights author no ``normalize`` (false: the intensity is the radiance), so a larger light is
brighter. The asset's lights are 15 and 24 cm in a 1 m box; here the box is 4 m and the lights
1 m and 1.2 m, so the penumbrae are wide (docs/radiometry.md, "Shadows of area lights"). Each
light asks for PCSS (``luces:shadow:filter = "pcss"``): the default PCF filter is a hard shadow.

The ring is a torus mesh around the ball's lower half, over the pedestal's base disc: its shadow
on the disc and the ball's on the floor are the penumbrae tests/test_area_shadows.py checks.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_courtyard import _aim, _material, new_stage  # noqa: E402  (the demo's helpers)
from make_shadow_scenes import _bind, _camera  # noqa: E402

HERE = Path(__file__).resolve().parent
BALL_RADIUS = 0.4
BALL_CENTRE = (0.0, 0.85, 0.0)
RING = (0.46, 0.045, 0.62)  # torus: major radius, minor radius, height of its centre line
TOP_LIGHT = 1.0  # edge of each overhead light (m)
TOP_HEIGHT = 2.4
TOP_OFFSET = 0.65  # each overhead light's centre is this far from the axis along x and z
SIDE_LIGHT = 1.2
SIDE_POSITION = (-1.9, 1.0, 0.9)


def torus(major: float, minor: float, segments: int = 48, sides: int = 12
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, vertex normals and triangles of a torus about +Y through the origin."""
    phi = np.arange(segments) * (2.0 * math.pi / segments)  # around the axis
    theta = np.arange(sides) * (2.0 * math.pi / sides)  # around the tube
    p, t = np.meshgrid(phi, theta, indexing="ij")
    normals = np.stack([np.cos(t) * np.cos(p), np.sin(t), np.cos(t) * np.sin(p)], axis=-1)
    centres = np.stack([major * np.cos(p), np.zeros_like(p), major * np.sin(p)], axis=-1)
    points = centres + minor * normals
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    a = i * sides + j
    b = ((i + 1) % segments) * sides + j
    c = ((i + 1) % segments) * sides + (j + 1) % sides
    d = i * sides + (j + 1) % sides
    triangles = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)])
    return points.reshape(-1, 3), normals.reshape(-1, 3), triangles


def _rect_light(stage: Usd.Stage, path: str, size: float, intensity: float, eye, target) -> None:
    light = UsdLux.RectLight.Define(stage, path)
    light.CreateWidthAttr(size)
    light.CreateHeightAttr(size)
    light.CreateIntensityAttr(intensity)
    light.GetPrim().CreateAttribute("luces:shadow:filter", Sdf.ValueTypeNames.Token, custom=False,
                                    variability=Sdf.VariabilityUniform).Set("pcss")
    _aim(light, eye, target)


def _cylinder(stage: Usd.Stage, path: str, radius: float, bottom: float, top: float, material) -> None:
    cylinder = UsdGeom.Cylinder.Define(stage, path)
    cylinder.CreateRadiusAttr(radius)
    cylinder.CreateHeightAttr(top - bottom)
    cylinder.CreateAxisAttr(UsdGeom.Tokens.y)
    cylinder.AddTranslateOp().Set(Gf.Vec3d(0.0, (top + bottom) / 2.0, 0.0))
    _bind(cylinder.GetPrim(), material)


def build(path: Path) -> None:
    stage = new_stage(path, (1, 1))
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    floor.CreatePointsAttr([(-4, 0, 4), (4, 0, 4), (4, 0, -2), (-4, 0, -2)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    floor.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    _bind(floor.GetPrim(), _material(stage, "/World/Looks/Floor", (0.5, 0.5, 0.5), 0.9))
    backdrop = UsdGeom.Mesh.Define(stage, "/World/Backdrop")
    backdrop.CreatePointsAttr([(-4, 0, -2), (4, 0, -2), (4, 3, -2), (-4, 3, -2)])
    backdrop.CreateFaceVertexCountsAttr([4])
    backdrop.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    backdrop.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    _bind(backdrop.GetPrim(), _material(stage, "/World/Looks/Backdrop", (0.45, 0.47, 0.5), 0.9))

    stone = _material(stage, "/World/Looks/Pedestal", (0.3, 0.3, 0.32), 0.6)
    _cylinder(stage, "/World/ShaderBall/Base", 0.6, 0.0, 0.08, stone)
    _cylinder(stage, "/World/ShaderBall/Column", 0.16, 0.08, 0.5, stone)
    ball = UsdGeom.Sphere.Define(stage, "/World/ShaderBall/Ball")
    ball.CreateRadiusAttr(BALL_RADIUS)
    ball.AddTranslateOp().Set(Gf.Vec3d(*BALL_CENTRE))
    _bind(ball.GetPrim(), _material(stage, "/World/Looks/Ball", (0.7, 0.25, 0.15), 0.35))
    points, normals, triangles = torus(RING[0], RING[1])
    ring = UsdGeom.Mesh.Define(stage, "/World/ShaderBall/Ring")
    ring.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    ring.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(triangles)))
    ring.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(triangles.reshape(-1).astype(np.int32)))
    ring.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(normals.astype(np.float32)))
    ring.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    ring.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    ring.AddTranslateOp().Set(Gf.Vec3d(0.0, RING[2], 0.0))
    _bind(ring.GetPrim(), _material(stage, "/World/Looks/Ring", (0.8, 0.8, 0.78), 0.3))

    for k, (sx, sz) in enumerate(((-1, 1), (1, 1), (1, -1), (-1, -1))):
        eye = (sx * TOP_OFFSET, TOP_HEIGHT, sz * TOP_OFFSET)
        _rect_light(stage, f"/World/Lights/Top{k}", TOP_LIGHT, 4.0, eye, (eye[0] * 0.5, 0.0, eye[2] * 0.5))
    _rect_light(stage, "/World/Lights/Side", SIDE_LIGHT, 3.0, SIDE_POSITION, BALL_CENTRE)
    _camera(stage, (0.0, 1.6, 3.6), (0.0, 0.55, 0.0), 40.0, 1.0)
    stage.GetRootLayer().Save()


if __name__ == "__main__":
    build(HERE / "shader_ball.usda")
