"""Scene -> USD stage (``luces convert``): what renderer/io/usd.py reads back as the same Scene.

Meshes become UsdGeom Meshes (prototypes under an abstract ``/Prototypes`` class, referenced by
each instance), materials UsdPreviewSurface networks with bindings, lights UsdLux prims with
ShapingAPI, ShadowAPI and ``luces:shadow:*`` attributes, cameras UsdGeom Cameras. Every light,
material and camera input is written from its row of the input table (renderer/scene/inputs.py),
under the row's USD name and type, so the writer and the reader cannot drift apart. Tracks become
time samples; the stage is metres and +Y up, with the scene's start/end time codes and rate. Gf's
row-vector matrices are our matrices transposed, once, here.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdLux, UsdShade, Vt

from ..errors import SceneError
from ..scene import CYLINDER, DISK, DISTANT, DOME, RECT, SPHERE, Camera, DomeSettings, Instance, Light, Material, Scene, Track
from ..scene import inputs
from ..scene.track import HELD

_LIGHT_TYPES = {DISTANT: UsdLux.DistantLight, SPHERE: UsdLux.SphereLight, RECT: UsdLux.RectLight,
                DISK: UsdLux.DiskLight, CYLINDER: UsdLux.CylinderLight,
                DOME: UsdLux.DomeLight}
_BOOL = Sdf.ValueTypeNames.Bool


def _vec3(v: Any) -> Gf.Vec3f:
    return Gf.Vec3f(*(float(x) for x in v))


# An input table type: its USD value type and how a Scene value becomes one.
_USD_TYPES: dict[str, tuple[Sdf.ValueTypeName, Callable[[Any], Any]]] = {
    inputs.FLOAT: (Sdf.ValueTypeNames.Float, float), inputs.DOUBLE: (Sdf.ValueTypeNames.Double, float),
    inputs.COLOR: (Sdf.ValueTypeNames.Color3f, _vec3), inputs.BOOL: (_BOOL, bool),
    inputs.INT: (Sdf.ValueTypeNames.Int, int), inputs.TOKEN: (Sdf.ValueTypeNames.Token, str),
    inputs.ASSET: (Sdf.ValueTypeNames.Asset, Sdf.AssetPath)}


def _matrix(m: Any) -> Gf.Matrix4d:
    """Our column-vector matrix as Gf's row-vector one: the one transpose."""
    return Gf.Matrix4d(np.asarray(m, dtype=np.float64).T.tolist())


def _visibility(v: Any) -> str:
    return UsdGeom.Tokens.inherited if bool(v) else UsdGeom.Tokens.invisible


def write_track(attr: Usd.Attribute, track: Track, convert: Callable[[Any], Any]) -> None:
    """A constant as the default value, samples as time samples. USD interpolates a whole stage
    one way (linear here), so a held float track is written with an extra sample one ulp before
    each key, holding the previous value: the same value at every time code."""
    if not track.is_animated:
        attr.Set(convert(track.values[0]))
        return
    held = track.interpolation == HELD and track.values.dtype.kind != "b"
    for k, (t, v) in enumerate(zip(track.times, track.values)):
        if held and k > 0:
            attr.Set(convert(track.values[k - 1]), Usd.TimeCode(math.nextafter(float(t), -math.inf)))
        attr.Set(convert(v), Usd.TimeCode(float(t)))


def write_inputs(prim: Usd.Prim, applies: str, target: Any, shadow: Any = None) -> None:
    """Every input table row of ``applies`` (a light kind, "material" or "camera") from ``target``
    (and its ``shadow`` settings, and its ``ies`` ones where it has a profile): the row's USD name
    and type, its API schema applied, ``luces:`` names as custom attributes; what
    renderer/io/usd.py reads back as the same values."""
    owners = {"": target, "shadow": shadow, "ies": getattr(target, "ies", None)}
    rows = [row for row in inputs.rows_for(applies) if owners[row.group] is not None]
    for api in dict.fromkeys(row.api for row in rows if row.api):
        getattr(UsdLux, api).Apply(prim)
    for row in rows:
        value_type, convert = _USD_TYPES[row.value_type]
        attr = prim.CreateAttribute(row.usd, value_type, custom=row.usd.startswith("luces:"))
        value = getattr(owners[row.group], row.scene_name)
        if row.animated:
            write_track(attr, value, convert)
        else:
            attr.Set(convert(value))


def write_usd(scene: Scene, path: str | Path) -> list[str]:
    """Write ``scene`` to ``path`` (.usda, .usdc or .usd), atomically; returns what USD cannot hold."""
    path = Path(path)
    if path.suffix.lower() not in (".usda", ".usdc", ".usd"):
        raise SceneError(f"cannot write USD to a {path.suffix or 'suffix-less'} file", file=str(path),
                         hint="name the output .usda (text) or .usdc/.usd (binary)")
    writer = _Writer(scene, path.resolve().parent)
    writer.write()
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        if not writer.stage.GetRootLayer().Export(str(tmp)):
            raise SceneError("USD could not write the file", file=str(path), hint="is the folder writable?")
        os.replace(tmp, path)
    except (OSError, Tf.ErrorException) as exc:
        raise SceneError(f"cannot write: {exc}", file=str(path), hint="is the folder writable?") from None
    finally:
        tmp.unlink(missing_ok=True)
    return writer.warnings


class _Writer:
    def __init__(self, scene: Scene, folder: Path) -> None:
        self.scene, self.folder = scene, folder
        self.renamed: dict[str, str] = {}  # Scene path -> prim path, where they differ
        self.stage = Usd.Stage.CreateInMemory()
        self.warnings: list[str] = []
        self.used: set[str] = set()
        self.placed: list[Usd.Prim] = []

    def write(self) -> None:
        stage, scene = self.stage, self.scene
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetStartTimeCode(scene.start)
        stage.SetEndTimeCode(scene.end)
        stage.SetTimeCodesPerSecond(scene.fps)
        stage.SetFramesPerSecond(scene.fps)
        stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
        if scene.ambient.is_animated:
            self.warnings.append("animated ambient cannot be stored in USD customLayerData; "
                                 f"wrote its value at time {scene.start:g}")
        data = {"luces:specularModel": scene.specular_model,
                "luces:ambient": Gf.Vec3d(*(float(x) for x in scene.ambient.at(scene.start)))}
        for key, name in (("supersample", "luces:supersample"), ("msaa", "luces:msaa")):
            if key in scene.render_defaults:
                data[name] = int(scene.render_defaults[key])
        stage.GetRootLayer().customLayerData = data
        materials = [self.material(m) for m in scene.materials]
        stage.CreateClassPrim("/Prototypes")
        prototypes = [self.prototype(i) for i in range(len(scene.meshes))]
        for inst in scene.instances:
            self.instance(inst, prototypes[inst.mesh], materials[inst.material])
        for light in scene.lights:
            self.light(light)
        for camera in scene.cameras:
            self.camera(camera)
        self.isolate()

    # -- paths ---------------------------------------------------------------------------------
    def path(self, wanted: str, group: str) -> Sdf.Path:
        """``wanted`` when it is a free absolute prim path, else a valid unique one under ``group``;
        missing ancestors become Scopes."""
        usable = Sdf.Path.IsValidPathString(wanted) and Sdf.Path(wanted).IsAbsolutePath() and \
            Sdf.Path(wanted).IsPrimPath()
        candidate = wanted if usable else \
            f"{group}/{Tf.MakeValidIdentifier(wanted.rsplit('/', 1)[-1] or 'prim')}"
        base, n = candidate, 1
        while candidate in self.used:
            candidate, n = f"{base}_{n}", n + 1
        self.used.add(candidate)
        if candidate != wanted:
            self.renamed[wanted] = candidate
        sdf = Sdf.Path(candidate)
        for ancestor in reversed(sdf.GetParentPath().GetPrefixes()):
            if not self.stage.GetPrimAtPath(ancestor):
                UsdGeom.Scope.Define(self.stage, ancestor)
        return sdf

    def xform(self, prim: Usd.Prim, track: Track) -> None:
        """The world transform as one matrix op."""
        write_track(UsdGeom.Xformable(prim).AddTransformOp().GetAttr(), track, _matrix)
        self.placed.append(prim)

    def isolate(self) -> None:
        """Prims below another placed prim ignore its transform (the Scene's transforms are
        already world transforms)."""
        placed = {prim.GetPath() for prim in self.placed}
        for prim in self.placed:
            if any(p in placed for p in prim.GetPath().GetParentPath().GetPrefixes()):
                UsdGeom.Xformable(prim).SetResetXformStack(True)

    # -- parts ---------------------------------------------------------------------------------
    def material(self, material: Material) -> UsdShade.Material:
        path = self.path(f"/World/Materials/{Tf.MakeValidIdentifier(material.name.rsplit('/', 1)[-1])}",
                         "/World/Materials")
        out = UsdShade.Material.Define(self.stage, path)
        shader = UsdShade.Shader.Define(self.stage, path.AppendChild("PreviewSurface"))
        shader.CreateIdAttr("UsdPreviewSurface")
        write_inputs(shader.GetPrim(), "material", material)
        out.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        return out

    def prototype(self, index: int) -> Sdf.Path:
        mesh = self.scene.meshes[index]
        path = self.path(f"/Prototypes/{Tf.MakeValidIdentifier(mesh.name.rsplit('/', 1)[-1])}", "/Prototypes")
        usd = UsdGeom.Mesh.Define(self.stage, path)
        points = mesh.points.astype(np.float32)
        usd.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
        usd.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.triangles), 3, dtype=np.int32)))
        usd.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.triangles.astype(np.int32).ravel()))
        usd.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        usd.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([points.min(axis=0), points.max(axis=0)])))
        normals = UsdGeom.PrimvarsAPI(usd).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray,
                                                          UsdGeom.Tokens.vertex)
        normals.Set(Vt.Vec3fArray.FromNumpy(mesh.normals.astype(np.float32)))
        return path

    def instance(self, inst: Instance, prototype: Sdf.Path, material: UsdShade.Material) -> None:
        usd = UsdGeom.Mesh.Define(self.stage, self.path(inst.path, "/World/Geometry"))
        prim = usd.GetPrim()
        prim.GetReferences().AddInternalReference(prototype)
        self.xform(prim, inst.transform)
        write_track(usd.CreateVisibilityAttr(), inst.visible, _visibility)
        usd.CreateDoubleSidedAttr(bool(inst.double_sided))
        UsdGeom.PrimvarsAPI(usd).CreatePrimvar("luces:castShadows", _BOOL, UsdGeom.Tokens.constant).Set(
            bool(inst.cast_shadows))
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)

    def light(self, light: Light) -> None:
        usd = _LIGHT_TYPES[light.kind].Define(self.stage, self.path(light.path, "/World/Lights"))
        prim = usd.GetPrim()
        self.xform(prim, light.transform)
        write_track(UsdGeom.Imageable(prim).CreateVisibilityAttr(), light.visible, _visibility)
        write_inputs(prim, light.kind, light, light.shadow)
        api = UsdLux.LightAPI(prim)
        for value, collection in ((light.shadow_link, api.GetShadowLinkCollectionAPI()),
                                  (light.light_link, api.GetLightLinkCollectionAPI())):
            if value is not None:
                includes, excludes, include_root = value
                collection.CreateIncludeRootAttr(bool(include_root))
                collection.CreateIncludesRel().SetTargets([Sdf.Path(self.renamed.get(p, p)) for p in includes])
                collection.CreateExcludesRel().SetTargets([Sdf.Path(self.renamed.get(p, p)) for p in excludes])
        if light.dome is not None:
            self.dome(usd, light.dome)

    def dome(self, usd: UsdLux.DomeLight, dome: DomeSettings) -> None:
        """Texture, pole axis and ``luces:sh:*``. The stage is Y up, so a pole axis of "scene" that
        meant a Z-up file's up axis is written as Z."""
        prim = usd.GetPrim()
        if dome.texture:
            texture = Path(dome.texture)
            try:
                texture = Path(os.path.relpath(texture, self.folder))
            except ValueError:  # another drive
                pass
            usd.CreateTextureFileAttr(Sdf.AssetPath(texture.as_posix()))
            usd.CreateTextureFormatAttr(dome.texture_format)
        pole = self.scene.up_axis if dome.pole_axis == "scene" else dome.pole_axis  # the dome's local axis
        if pole != "Y":
            prim.CreateAttribute("poleAxis", Sdf.ValueTypeNames.Token, custom=True).Set(pole)
        if dome.coefficients is not None:
            prim.CreateAttribute("luces:sh:coefficients", Sdf.ValueTypeNames.Double3Array, custom=True).Set(
                Vt.Vec3dArray.FromNumpy(np.asarray(dome.coefficients, dtype=np.float64)))
        for name, kind, value in (("order", Sdf.ValueTypeNames.Int, int(dome.order)),
                                  ("extractSun", _BOOL, bool(dome.extract_sun)),
                                  ("shadowed", _BOOL, bool(dome.shadowed)),
                                  ("perVertex", _BOOL, bool(dome.per_vertex))):
            prim.CreateAttribute(f"luces:sh:{name}", kind, custom=True).Set(value)

    def camera(self, camera: Camera) -> None:
        usd = UsdGeom.Camera.Define(self.stage, self.path(camera.path, "/World/Cameras"))
        self.xform(usd.GetPrim(), camera.transform)
        usd.CreateProjectionAttr(UsdGeom.Tokens.perspective)
        write_inputs(usd.GetPrim(), "camera", camera)
        usd.CreateClippingRangeAttr(Gf.Vec2f(float(camera.near), float(camera.far)))
