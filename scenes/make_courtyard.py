"""Writes scenes/courtyard.usda, the demo and benchmark scene (run: python scenes/make_courtyard.py).

25 UV spheres (r 0.75, 64x32) on a 5x5 grid 3 m apart on a 24 m ground quad; a distant light
turning 90 degrees about Y over 48 frames, two 25-degree spot lights at (+-6, 8, 6) aimed at the
origin, and a point light orbiting at radius 5, height 3, once per 48 frames.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from renderer.scene.camera import look_at  # noqa: E402
from renderer.scene.shapes import sphere  # noqa: E402

FRAMES = (1, 48)
COLOURS = [(0.80, 0.20, 0.15), (0.85, 0.65, 0.20), (0.25, 0.60, 0.30), (0.20, 0.40, 0.80), (0.70, 0.70, 0.72)]


def _gf(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(*m.T.reshape(-1).tolist())  # our column-vector matrix -> Gf row-vector


def _material(stage: Usd.Stage, path: str, colour, roughness: float) -> UsdShade.Material:
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*colour))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def _aim(xformable: UsdGeom.Xformable, eye, target) -> None:
    xformable.AddTransformOp().Set(_gf(look_at(eye, target)))


def new_stage(path: Path, frames: tuple[int, int] = FRAMES) -> Usd.Stage:
    """A Y-up, metre stage at 24 fps over ``frames`` with /World as its default prim."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(frames[0])
    stage.SetEndTimeCode(frames[1])
    stage.SetTimeCodesPerSecond(24)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    return stage


def build(path: Path) -> None:
    stage = new_stage(path)

    # One sphere mesh, referenced by the 25 balls.
    proto = stage.CreateClassPrim("/Prototypes")
    ball = sphere(0.75, segments=64, rings=32)
    mesh = UsdGeom.Mesh.Define(stage, "/Prototypes/Ball")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(ball.points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(ball.triangles)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(ball.triangles.reshape(-1).astype(np.int32)))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(ball.normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    assert proto

    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    ground.CreatePointsAttr([(-12, 0, 12), (12, 0, 12), (12, 0, -12), (-12, 0, -12)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    UsdShade.MaterialBindingAPI.Apply(ground.GetPrim()).Bind(
        _material(stage, "/World/Looks/Ground", (0.5, 0.5, 0.5), 0.8))

    looks = [_material(stage, f"/World/Looks/Ball{i}", c, 0.3 + 0.1 * i) for i, c in enumerate(COLOURS)]
    for row in range(5):
        for col in range(5):
            xf = UsdGeom.Xform.Define(stage, f"/World/Balls/Ball_{row}_{col}")
            xf.AddTranslateOp().Set(Gf.Vec3d(-6 + 3 * col, 0.75, -6 + 3 * row))
            inst = stage.DefinePrim(f"/World/Balls/Ball_{row}_{col}/Mesh")
            inst.GetReferences().AddInternalReference("/Prototypes/Ball")
            UsdShade.MaterialBindingAPI.Apply(inst).Bind(looks[col])

    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    focal = 50.0
    vertical = 2 * focal * math.tan(math.radians(20.0))
    cam.CreateFocalLengthAttr(focal)
    cam.CreateVerticalApertureAttr(vertical)
    cam.CreateHorizontalApertureAttr(vertical * 16 / 9)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 200.0))
    _aim(cam, (0, 9, 16), (0, 0.5, 0))

    sun = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    sun.CreateIntensityAttr(2.5)
    sun.CreateNormalizeAttr(True)
    sun.CreateColorAttr(Gf.Vec3f(1.0, 0.96, 0.9))
    turn = sun.AddRotateYOp()
    turn.Set(0.0, FRAMES[0])
    turn.Set(90.0, FRAMES[1])
    sun.AddRotateXOp().Set(-50.0)

    for name, x in (("SpotLeft", -6.0), ("SpotRight", 6.0)):
        spot = UsdLux.SphereLight.Define(stage, f"/World/Lights/{name}")
        spot.CreateRadiusAttr(0.1)
        spot.CreateIntensityAttr(700.0)
        spot.CreateNormalizeAttr(True)
        shaping = UsdLux.ShapingAPI.Apply(spot.GetPrim())
        shaping.CreateShapingConeAngleAttr(25.0)
        shaping.CreateShapingConeSoftnessAttr(0.2)
        _aim(spot, (x, 8, 6), (0, 0, 0))

    orbit = UsdGeom.Xform.Define(stage, "/World/Lights/Orbit")
    spin = orbit.AddRotateYOp()
    spin.Set(0.0, FRAMES[0])
    spin.Set(360.0, FRAMES[1] + 1)
    lamp = UsdLux.SphereLight.Define(stage, "/World/Lights/Orbit/Lamp")
    lamp.CreateRadiusAttr(0.15)
    lamp.CreateIntensityAttr(150.0)
    lamp.CreateNormalizeAttr(True)
    lamp.CreateEnableColorTemperatureAttr(True)
    lamp.CreateColorTemperatureAttr(3200.0)
    lamp.AddTranslateOp().Set(Gf.Vec3d(5, 3, 0))
    stage.GetRootLayer().Save()


if __name__ == "__main__":
    build(Path(__file__).resolve().parent / "courtyard.usda")
