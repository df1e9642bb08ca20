"""Writes the shadow test scenes (run: python scenes/make_shadow_scenes.py).

Each stresses one kind of shadow map against the exact reference (tests/test_shadows.py,
benchmarks/shadow_quality.py):

- ``shadow_box.usda``: a 1 m cube resting on a 30 m ground quad under a distant light 80 degrees
  from the ground's normal (a 5.7 m grazing shadow: acne, peter-panning and the ortho fit).
- ``pillar_ring.usda``: a point light 1.5 m above the centre of a ring of eight pillars (radius
  3 m, some on the cube map's diagonal face seams): cube shadow maps and their seams.
- ``spot_table.usda``: a spot light under a table, aimed at the floor, with the legs, a ball and
  a crate casting into the cone: the perspective frustum with a close near plane.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_courtyard import _aim, _material  # noqa: E402  (the demo's UsdPreviewSurface and aiming helpers)

HERE = Path(__file__).resolve().parent
SUN_ZENITH = 80.0  # degrees between the ground's normal and the direction to the distant light
SUN_AZIMUTH = 30.0  # about +Y, so the shadow runs diagonally across the shadow map's texel grid


def _stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(1)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    return stage


def _bind(prim: Usd.Prim, material) -> None:
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def _ground(stage: Usd.Stage, size: float, colour=(0.5, 0.5, 0.5)) -> None:
    s = size / 2.0
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    ground.CreatePointsAttr([(-s, 0, s), (s, 0, s), (s, 0, -s), (-s, 0, -s)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    _bind(ground.GetPrim(), _material(stage, "/World/Looks/Ground", colour, 0.8))


def _cube(stage: Usd.Stage, path: str, centre, size, material) -> None:
    """A UsdGeom.Cube of edge 1 scaled to ``size`` (x, y, z) and moved to ``centre``."""
    cube = UsdGeom.Cube.Define(stage, path)
    cube.CreateSizeAttr(1.0)
    cube.AddTranslateOp().Set(Gf.Vec3d(*centre))
    cube.AddScaleOp().Set(Gf.Vec3f(*size))
    _bind(cube.GetPrim(), material)


def _camera(stage: Usd.Stage, eye, target, vertical_fov: float, aspect: float) -> None:
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    focal = 35.0
    vertical = 2 * focal * math.tan(math.radians(vertical_fov / 2))
    cam.CreateFocalLengthAttr(focal)
    cam.CreateVerticalApertureAttr(vertical)
    cam.CreateHorizontalApertureAttr(vertical * aspect)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, 200.0))
    _aim(cam, eye, target)


def sun_direction(zenith: float = SUN_ZENITH, azimuth: float = SUN_AZIMUTH) -> np.ndarray:
    """Unit vector towards the distant light of shadow_box.usda (its +Z after rotateY . rotateX)."""
    e, a = math.radians(90.0 - zenith), math.radians(azimuth)
    return np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])


def shadow_box(path: Path) -> None:
    stage = _stage(path)
    _ground(stage, 30.0)
    _cube(stage, "/World/Box", (0.0, 0.5, 0.0), (1.0, 1.0, 1.0),
          _material(stage, "/World/Looks/Box", (0.8, 0.3, 0.2), 0.5))
    sun = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    sun.CreateIntensityAttr(10.0)
    sun.CreateNormalizeAttr(True)
    sun.AddRotateYOp().Set(SUN_AZIMUTH)
    sun.AddRotateXOp().Set(-(90.0 - SUN_ZENITH))
    away = -sun_direction()
    away[1] = 0.0
    away /= np.linalg.norm(away)
    side = np.array([away[2], 0.0, -away[0]])
    middle = away * 2.8
    _camera(stage, tuple(middle + side * 6.0 + (0, 4.0, 0) - away * 1.5), tuple(middle), 45.0, 16 / 9)
    stage.GetRootLayer().Save()


def pillar_ring(path: Path) -> None:
    stage = _stage(path)
    _ground(stage, 24.0)
    stone = _material(stage, "/World/Looks/Stone", (0.75, 0.72, 0.65), 0.6)
    for k in range(8):
        a = math.radians(45.0 * k + (0.0 if k % 2 == 0 else 10.0))  # even ones on the cube seams
        pillar = UsdGeom.Cylinder.Define(stage, f"/World/Pillars/Pillar_{k}")
        pillar.CreateRadiusAttr(0.25)
        pillar.CreateHeightAttr(3.0)
        pillar.CreateAxisAttr(UsdGeom.Tokens.y)
        pillar.AddTranslateOp().Set(Gf.Vec3d(3.0 * math.cos(a), 1.5, 3.0 * math.sin(a)))
        _bind(pillar.GetPrim(), stone)
    lamp = UsdLux.SphereLight.Define(stage, "/World/Lights/Lamp")
    lamp.CreateRadiusAttr(0.05)
    lamp.CreateIntensityAttr(400.0)
    lamp.CreateNormalizeAttr(True)
    lamp.AddTranslateOp().Set(Gf.Vec3d(0.0, 1.5, 0.0))
    _camera(stage, (0.0, 13.0, 9.0), (0.0, 0.0, 0.5), 50.0, 1.0)
    stage.GetRootLayer().Save()


def spot_table(path: Path) -> None:
    stage = _stage(path)
    _ground(stage, 12.0, (0.6, 0.6, 0.6))
    wood = _material(stage, "/World/Looks/Wood", (0.45, 0.28, 0.15), 0.4)
    _cube(stage, "/World/Table/Top", (0.0, 0.74, 0.0), (2.0, 0.06, 1.2), wood)
    for i, (x, z) in enumerate((x, z) for x in (-0.9, 0.9) for z in (-0.5, 0.5)):
        _cube(stage, f"/World/Table/Leg_{i}", (x, 0.355, z), (0.07, 0.71, 0.07), wood)
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.CreateRadiusAttr(0.15)
    ball.AddTranslateOp().Set(Gf.Vec3d(0.45, 0.15, 0.55))
    _bind(ball.GetPrim(), _material(stage, "/World/Looks/Ball", (0.2, 0.4, 0.8), 0.3))
    _cube(stage, "/World/Crate", (-0.6, 0.2, 0.75), (0.4, 0.4, 0.4),
          _material(stage, "/World/Looks/Crate", (0.7, 0.6, 0.3), 0.7))
    spot = UsdLux.SphereLight.Define(stage, "/World/Lights/Spot")
    spot.CreateRadiusAttr(0.04)
    spot.CreateIntensityAttr(40.0)
    spot.CreateNormalizeAttr(True)
    shaping = UsdLux.ShapingAPI.Apply(spot.GetPrim())
    shaping.CreateShapingConeAngleAttr(60.0)
    shaping.CreateShapingConeSoftnessAttr(0.1)
    _aim(spot, (-0.1, 0.6, -0.1), (0.3, 0.0, 0.6))
    UsdLux.DomeLight.Define(stage, "/World/Lights/Fill").CreateIntensityAttr(0.3)  # unshadowed ambient
    _camera(stage, (0.9, 1.3, 3.6), (0.1, 0.3, 0.2), 50.0, 1.0)
    stage.GetRootLayer().Save()


SCENES = {"shadow_box.usda": shadow_box, "pillar_ring.usda": pillar_ring, "spot_table.usda": spot_table}

if __name__ == "__main__":
    for name, build in SCENES.items():
        build(HERE / name)
