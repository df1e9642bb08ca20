"""Writes scenes/many_lights.usda, the plan benchmark's many-lights scene (run: python scenes/make_many_lights.py).

The courtyard's layout (25 spheres r 0.75 on a 5x5 grid 3 m apart, 24 m ground, the same camera)
lit by 32 sphere lights: 28 small static coloured lights on a ring (radius 10 m, 2 m up) with
shadows off, and 4 shadowed, animated ones: two 30-degree spots at 8 m swinging about Y on parent
transforms (a quarter turn each way over 48 frames) and two point lights bobbing between 2 and 4 m
while they cross the grid. So the plan keeps 4 of 32 lights in the shadow passes and re-renders
every one of those on every frame.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from renderer.scene.camera import look_at  # noqa: E402
sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_courtyard import new_stage  # noqa: E402  (the demo's stage conventions)

FRAMES = (1, 48)
STATIC_LIGHTS = 28
RING_RADIUS, RING_HEIGHT = 10.0, 2.0
CAMERA_EYE, CAMERA_TARGET = (0.0, 9.0, 16.0), (0.0, 0.0, 0.0)


def _gf(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(*m.T.reshape(-1).tolist())  # our column-vector matrix -> Gf row-vector


def _hue(i: int, n: int) -> Gf.Vec3f:
    """A saturated colour around the hue circle, so the 28 static lights are told apart."""
    h = 6.0 * i / n
    rgb = [max(0.0, min(1.0, abs((h + k) % 6.0 - 3.0) - 1.0)) for k in (0.0, 4.0, 2.0)]
    return Gf.Vec3f(*(0.25 + 0.75 * c for c in rgb))


def _sphere_light(stage: Usd.Stage, path: str, intensity: float, colour: Gf.Vec3f,
                  shadowed: bool) -> UsdLux.SphereLight:
    light = UsdLux.SphereLight.Define(stage, path)
    light.CreateIntensityAttr(intensity)
    light.CreateNormalizeAttr(True)
    light.CreateRadiusAttr(0.1)
    light.CreateColorAttr(colour)
    UsdLux.ShadowAPI.Apply(light.GetPrim()).CreateShadowEnableAttr(shadowed)
    return light


def build(path: Path) -> None:
    stage = new_stage(path, FRAMES)

    look = UsdShade.Material.Define(stage, "/World/Looks/Grey")
    shader = UsdShade.Shader.Define(stage, "/World/Looks/Grey/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.6, 0.6, 0.6))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    look.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")

    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    ground.CreatePointsAttr([(-12, 0, 12), (12, 0, 12), (12, 0, -12), (-12, 0, -12)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    UsdShade.MaterialBindingAPI.Apply(ground.GetPrim()).Bind(look)
    for row in range(5):
        for col in range(5):
            ball = UsdGeom.Sphere.Define(stage, f"/World/Balls/Ball_{row}_{col}")
            ball.CreateRadiusAttr(0.75)
            ball.AddTranslateOp().Set(Gf.Vec3d(3.0 * col - 6.0, 0.75, 3.0 * row - 6.0))
            UsdShade.MaterialBindingAPI.Apply(ball.GetPrim()).Bind(look)

    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(50.0)
    cam.CreateHorizontalApertureAttr(64.70582)
    cam.CreateVerticalApertureAttr(36.397022)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 200.0))
    cam.AddTransformOp().Set(_gf(look_at(CAMERA_EYE, CAMERA_TARGET)))

    UsdGeom.Xform.Define(stage, "/World/Lights")
    for i in range(STATIC_LIGHTS):
        a = 2.0 * math.pi * i / STATIC_LIGHTS
        light = _sphere_light(stage, f"/World/Lights/Ring_{i:02d}", 60.0, _hue(i, STATIC_LIGHTS), shadowed=False)
        light.AddTranslateOp().Set(Gf.Vec3d(RING_RADIUS * math.cos(a), RING_HEIGHT, RING_RADIUS * math.sin(a)))

    for side, name in ((-1.0, "SwingLeft"), (1.0, "SwingRight")):
        pivot = UsdGeom.Xform.Define(stage, f"/World/Lights/{name}Pivot")
        turn = pivot.AddRotateYOp()
        turn.Set(-45.0 * side, FRAMES[0])
        turn.Set(45.0 * side, FRAMES[1])
        spot = _sphere_light(stage, f"/World/Lights/{name}Pivot/{name}", 900.0, Gf.Vec3f(1.0, 0.95, 0.85), True)
        shaping = UsdLux.ShapingAPI.Apply(spot.GetPrim())
        shaping.CreateShapingConeAngleAttr(30.0)
        shaping.CreateShapingConeSoftnessAttr(0.2)
        spot.AddTransformOp().Set(_gf(look_at((6.0 * side, 8.0, 0.0), (2.0 * side, 0.0, 0.0))))

    for k, name in enumerate(("BobA", "BobB")):
        lamp = _sphere_light(stage, f"/World/Lights/{name}", 150.0, Gf.Vec3f(1.0, 0.8, 0.6), True)
        move = lamp.AddTranslateOp()
        z = -4.5 + 9.0 * k
        for f in range(FRAMES[0], FRAMES[1] + 1):
            s = (f - FRAMES[0]) / (FRAMES[1] - FRAMES[0])
            x = (-7.5 + 15.0 * s) * (1.0 if k == 0 else -1.0)
            move.Set(Gf.Vec3d(x, 3.0 + math.sin(2.0 * math.pi * s + k * math.pi), z), float(f))

    stage.GetRootLayer().Save()


if __name__ == "__main__":
    build(Path(__file__).resolve().parent / "many_lights.usda")
