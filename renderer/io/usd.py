"""USD stage -> Scene (usd-core).

The one place that knows USD: UsdGeom meshes and implicit prims, cameras, UsdLux lights with
ShapingAPI/ShadowAPI, UsdPreviewSurface materials. Gf's row-vector matrices are transposed here,
once, and the stage is converted to metres and +Y up.
"""
from __future__ import annotations

import logging
import math
import os
import re
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
from pxr import Gf, Tf, Usd, UsdGeom, UsdLux, UsdShade

from ..errors import SceneError
from ..frames import MAX_FRAMES
from ..scene import (DISK, DISTANT, DOME, PHONG, RECT, SPHERE, BLINN_PHONG, Camera, DomeSettings, Instance, Light,
                     Material, Mesh, Scene, Track)
from ..scene import inputs, shapes
from ..scene.camera import look_at
from ..scene.meshprep import build_mesh, fits_float32, topology_problem
from ..scene.track import HELD, LINEAR
from ..usershaders import LIGHT, SHADOW_FILTER, SURFACE
from .usd_shaders import read_bindings

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
_LIGHT_KINDS = {"DistantLight": DISTANT, "SphereLight": SPHERE, "RectLight": RECT, "DiskLight": DISK,
                "DomeLight": DOME}
_RENDERED_PURPOSES = (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)
_IGNORED_TYPES = {"", "Xform", "Scope", "Material", "Shader", "NodeGraph", "GeomSubset", "Camera",
                  "RenderSettings", "RenderProduct", "RenderVar"}
# Applied light schemas that make geometry emit: the geometry is drawn, its emission is not applied.
_EMITTING_APIS = ("MeshLightAPI", "VolumeLightAPI")


log = logging.getLogger(__name__)


def load_usd(path: str | Path, camera: str | None = None, strict: bool = False) -> Scene:
    """Read a USD stage into a Scene; problems that do not stop the render go to ``scene.warnings``.

    ``strict`` turns composition errors (missing sublayers, references, payloads; cycles), which
    USD itself only warns about, into a SceneError."""
    return _Loader(Path(path), camera, strict).load()


def _matrix(m: Gf.Matrix4d) -> np.ndarray:
    """Gf (row vectors) to our column-vector convention: the one transpose."""
    return np.array(m, dtype=np.float64).T


class _Loader:
    def __init__(self, path: Path, camera: str | None, strict: bool = False) -> None:
        self.path, self.camera_path, self.strict = path, camera, strict
        self.file = str(path)
        self.warnings: list[str] = []
        self.unsupported: set[str] = set()
        self.pre_2102: list[str] = []  # light attributes read by their pre-21.02 names

    # -- stage ---------------------------------------------------------------------------------
    def open(self) -> Usd.Stage:
        if not self.path.exists():
            raise SceneError("file not found", file=self.file, hint="check the path")
        if self.path.suffix.lower() not in USD_SUFFIXES:
            raise SceneError(f"not a USD file (suffix {self.path.suffix!r})", file=self.file,
                             hint=f"use one of {', '.join(USD_SUFFIXES)} or a .json scene")
        with usd_diagnostics_to_log():
            try:
                stage = Usd.Stage.Open(str(self.path))
            except Tf.ErrorException as exc:
                raise SceneError(f"cannot read USD: {_usd_reason(str(exc), self.path.name)}", file=self.file,
                                 hint="fix the file (usdcat or usdchecker show the problem)") from exc
        if stage is None:
            raise SceneError("cannot open USD stage", file=self.file, hint="is it a valid USD file?")
        self.composition_errors(stage)
        return stage

    def composition_errors(self, stage: Usd.Stage) -> None:
        """One located line per composition error: a warning, or a SceneError when ``strict``."""
        seen: set[str] = set()
        for error in stage.GetCompositionErrors():
            text = _composition_text(str(error))
            where = str(error.rootSite.path)
            layer = error.rootSite.layerStack.rootLayer
            line = f"{layer.realPath or layer.identifier}:{where}: {text}"
            if line in seen:
                continue
            seen.add(line)
            log.debug("USD composition error: %s", error)
            if self.strict:
                raise SceneError(f"composition error: {text}", file=layer.realPath or layer.identifier,
                                 where=where, hint="fix the asset path or the arc, or load without --strict")
            self.warnings.append(f"{line} (composed without it)")

    def load(self) -> Scene:
        stage = self.open()
        self.stage = stage
        mpu = UsdGeom.GetStageMetersPerUnit(stage)
        if not (math.isfinite(mpu) and mpu > 0):
            raise SceneError(f"metersPerUnit is {mpu}", file=self.file, hint="set a positive metersPerUnit")
        self.mpu = mpu
        self.to_world = np.diag([mpu, mpu, mpu, 1.0])
        if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
            rot = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
            self.to_world = rot @ self.to_world
        self.start = stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 1.0
        self.end = stage.GetEndTimeCode() if stage.HasAuthoredTimeCodeRange() else self.start
        if not abs(self.end - self.start) <= MAX_FRAMES:
            raise SceneError(f"the time code range {self.start:g}..{self.end:g} spans more than {MAX_FRAMES} frames",
                             file=self.file, hint="set startTimeCode and endTimeCode to the shot's range")
        self.frames = np.arange(math.floor(self.start), math.ceil(self.end) + 1, dtype=np.float64)
        self.interpolation = HELD if stage.GetInterpolationType() == Usd.InterpolationTypeHeld else LINEAR
        self.xform_cache = UsdGeom.XformCache()

        scene = Scene(source=self.file, start=self.start, end=self.end, fps=stage.GetTimeCodesPerSecond())
        self.scene = scene
        self.material_index: dict[str, int] = {}
        self.mesh_index: dict[tuple, int] = {}
        self._layer_settings(stage, scene)

        it = iter(Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
        for prim in it:
            imageable = UsdGeom.Imageable(prim)
            if imageable and imageable.ComputePurpose() not in _RENDERED_PURPOSES:
                it.PruneChildren()
                continue
            try:
                if not self.add_prim(prim, prim.GetTypeName()):
                    it.PruneChildren()
            except Tf.ErrorException as exc:  # USD refusing a value, e.g. a string xformOp:scale
                raise SceneError(f"USD cannot evaluate the prim: {_usd_reason(str(exc), self.path.name)}",
                                 file=self.file, where=str(prim.GetPath()),
                                 hint="author values of the types the schema gives") from exc

        if not scene.instances:
            raise SceneError("the stage has no renderable geometry", file=self.file,
                             hint="add a UsdGeom Mesh or implicit prim with purpose default or render")
        self.choose_camera(scene)
        self.warn_pre_2102()
        scene.warnings = self.warnings
        scene.up_axis = "Z" if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else "Y"
        return scene

    def add_prim(self, prim: Usd.Prim, type_name: str) -> bool:
        """Read one prim into the Scene; False when its children are to be skipped."""
        if prim.IsA(UsdGeom.Gprim) and prim.HasAPI(UsdLux.LightAPI):
            self.warn_emitting_geometry(prim)
            self.add_gprim(prim, type_name)
        elif prim.HasAPI(UsdLux.LightAPI) or type_name in _LIGHT_KINDS:
            self.add_light(prim, type_name)
        elif prim.IsA(UsdLux.LightFilter):
            self.warn_once("LightFilter", f"{prim.GetPath()}: LightFilter prims ({type_name}) are not applied: "
                                          "the lights they filter light as if unfiltered")
        elif prim.IsA(UsdGeom.Camera):
            self.add_camera(prim)
        elif prim.IsA(UsdGeom.Gprim):
            self.add_gprim(prim, type_name)
        elif type_name not in _IGNORED_TYPES and not prim.IsA(UsdGeom.Xformable) and type_name:
            self.warn_unsupported(prim, type_name)
        elif type_name in ("PointInstancer",):
            self.warn_unsupported(prim, type_name)
            return False
        return True

    def _layer_settings(self, stage: Usd.Stage, scene: Scene) -> None:
        data = stage.GetRootLayer().customLayerData or {}
        model = data.get("luces:specularModel", BLINN_PHONG)
        if model not in (BLINN_PHONG, PHONG):
            raise SceneError(f"luces:specularModel is {model!r}", file=self.file, where="customLayerData",
                             hint="use 'blinn-phong' or 'phong'")
        scene.specular_model = model
        for key, name in (("luces:supersample", "supersample"), ("luces:shadowBudget", "shadow_budget_mib")):
            if key in data:
                value = data[key]
                if not inputs.is_number(value) or not math.isfinite(value) or not float(value).is_integer():
                    raise SceneError(f"customLayerData {key} is {_short(value)}, not an integer", file=self.file,
                                     where="customLayerData", hint="author an int, e.g. 2")
                scene.render_defaults[name] = int(value)
        if "luces:ambient" in data:
            value = data["luces:ambient"]
            try:
                ambient = inputs.as_color(value)
            except TypeError:
                raise SceneError(f"customLayerData luces:ambient is {_short(value)}, not three numbers",
                                 file=self.file, where="customLayerData", hint="author a double3") from None
            scene.ambient = Track.constant(self._finite(np.array(ambient, dtype=np.float64),
                                                        "customLayerData", "luces:ambient"))

    def warn_once(self, kind: str, text: str) -> None:
        """``text``, the first time a stage has something of ``kind`` that Luces does not apply."""
        if kind not in self.unsupported:
            self.unsupported.add(kind)
            self.warnings.append(text)

    def warn_emitting_geometry(self, prim: Usd.Prim) -> None:
        applied = [api for api in _EMITTING_APIS if api in prim.GetAppliedSchemas()] or ["LightAPI"]
        self.warn_once(applied[0], f"{prim.GetPath()}: {applied[0]} emission is not applied: the "
                                   f"{prim.GetTypeName()} is drawn as plain geometry (and any others with it)")

    def warn_unsupported(self, prim: Usd.Prim, type_name: str) -> None:
        if type_name not in self.unsupported:
            self.unsupported.add(type_name)
            self.warnings.append(f"{prim.GetPath()}: unsupported prim type {type_name}, skipped "
                                 "(and any others of this type)")

    # -- time ----------------------------------------------------------------------------------
    def _finite(self, value: np.ndarray, where: str, attr: str) -> np.ndarray:
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise SceneError(f"attribute {attr} holds NaN or inf", file=self.file, where=where,
                             hint="author finite values")
        return value

    def attr_track(self, attr: Usd.Attribute, default: Any, convert: Callable[[Any], Any] = lambda v: v) -> Track:
        """Track of an attribute's authored samples (or its value / the schema default)."""
        where = str(attr.GetPrim().GetPath()) if attr else ""
        name = attr.GetName() if attr else ""
        times = attr.GetTimeSamples() if attr and attr.HasAuthoredValue() else []
        if len(times) > 1:
            raw = [attr.Get(t) for t in times]
            # e.g. a float that value clips turn into a color3f, or an array whose length changes
            if len({(type(v), len(v) if hasattr(v, "__len__") else None) for v in raw}) > 1:
                raise SceneError(f"attribute {name} changes type between time samples", file=self.file,
                                 where=where, hint="author every sample with the same type")
            arr = self._finite(np.asarray([np.asarray(convert(v)) for v in raw]), where, name)
            return Track.sampled(times, arr, self.interpolation if arr.dtype.kind != "b" else HELD)
        value = attr.Get() if attr and attr.HasValue() else None
        if value is None and len(times) == 1:
            value = attr.Get(times[0])
        value = default if value is None else convert(value)
        return Track.constant(self._finite(np.asarray(value), where, name))

    def read_inputs(self, prim: Usd.Prim, applies: str, target: Any, shadow: Any = None,
                    attribute: Callable[[Usd.Prim, str], Usd.Attribute | None] | None = None) -> None:
        """Set ``target``'s (and ``shadow``'s) fields from the input table rows of ``applies``, each
        converted, checked over all its time samples and clamped or refused as its row says.
        Inputs the prim does not have keep the Scene's defaults."""
        where = str(prim.GetPath())
        for row in inputs.rows_for(applies):
            attr = attribute(prim, row.usd) if attribute else self.input_attribute(prim, row.usd, row.pre_2102)
            if not attr:
                continue
            owner = shadow if row.in_shadow else target
            if not row.animated:
                value = attr.Get() if attr.HasValue() else None
                if value is not None:
                    setattr(owner, row.scene_name,
                            inputs.check_setting(row, value, file=self.file, where=where, mpu=self.mpu))
                continue

            def convert(value: Any, row: inputs.Input = row) -> Any:
                try:
                    return inputs.convert(row, value, self.mpu)
                except TypeError as exc:
                    raise SceneError(f"attribute {row.usd} is {_short(value)}, {exc}", file=self.file, where=where,
                                     hint=f"author a {row.type} value") from None

            track = self.attr_track(attr, inputs.convert(row, row.default, self.mpu), convert)
            track = inputs.check(row, track, file=self.file, where=where, animated=attr.GetNumTimeSamples() > 0,
                                 warnings=self.warnings)
            setattr(owner, row.scene_name, track)

    def input_attribute(self, prim: Usd.Prim, name: str, old: str | None) -> Usd.Attribute:
        """The attribute ``name``; where only its pre-UsdLux-21.02 name ``old`` (no ``inputs:``)
        holds a value, that one, noted for the stage's one deprecation warning. When both are
        authored ``inputs:`` wins, as it does for UsdLux's own readers."""
        attr = prim.GetAttribute(name)
        if old is None or (attr and attr.HasAuthoredValue()):
            return attr
        legacy = prim.GetAttribute(old)
        if legacy and legacy.HasAuthoredValue():
            self.pre_2102.append(f"{prim.GetPath()}.{old}")
            return legacy
        return attr

    def warn_pre_2102(self) -> None:
        """One warning per stage for light attributes written with their pre-21.02 names."""
        if self.pre_2102:
            more = len(self.pre_2102) - 1
            self.warnings.append(
                f"{self.pre_2102[0]}{f' and {more} more light attributes' if more else ''}: pre-21.02 UsdLux "
                "names without inputs: (deprecated); read as their inputs: forms, which win where both are "
                "authored (re-save the lights with inputs: names)")

    def world_track(self, prim: Usd.Prim, rigid: bool = False) -> Track:
        """Object-to-world matrices, sampled at every frame when anything above the prim moves.

        ``rigid`` (cameras, lights) keeps the local axes in metres-per-metre: the stage's unit
        scale moves their position but does not scale them (their sizes are converted instead).
        """
        local_units = np.diag([1.0 / self.mpu] * 3 + [1.0]) if rigid else np.eye(4)
        moving = False
        p = prim
        while p and not p.IsPseudoRoot():
            xf = UsdGeom.Xformable(p)
            if xf and xf.TransformMightBeTimeVarying():
                moving = True
                break
            p = p.GetParent()
        times: Any = [Usd.TimeCode.Default()]
        if moving:
            # every frame of the range, plus samples authored outside it (held beyond, as USD does)
            authored: set[float] = set()
            p = prim
            while p and not p.IsPseudoRoot():
                xf = UsdGeom.Xformable(p)
                if xf:
                    authored.update(xf.GetTimeSamples())
                p = p.GetParent()
            times = sorted(set(self.frames.tolist()) | authored)
            if len(times) < 2:
                moving = False
                times = [Usd.TimeCode.Default()]
        mats = []
        for t in times:
            self.xform_cache.SetTime(t if moving else Usd.TimeCode.EarliestTime())
            mats.append(self.to_world @ _matrix(self.xform_cache.GetLocalToWorldTransform(prim)) @ local_units)
        mats = self._finite(np.asarray(mats), str(prim.GetPath()), "xformOp (transform)")
        if not fits_float32(mats):
            raise SceneError("attribute xformOp (transform) is past 32-bit float range, at most 3.4e38",
                             file=self.file, where=str(prim.GetPath()), hint="author a smaller scale or translation")
        return Track.sampled(times, mats) if moving else Track.constant(mats[0])

    def visibility_track(self, prim: Usd.Prim) -> Track:
        imageable = UsdGeom.Imageable(prim)
        animated = False
        p = prim
        while p and not p.IsPseudoRoot():
            vis = UsdGeom.Imageable(p).GetVisibilityAttr() if UsdGeom.Imageable(p) else None
            if vis and vis.GetNumTimeSamples() > 1:
                animated = True
                break
            p = p.GetParent()
        if not animated:
            return Track.constant(imageable.ComputeVisibility() != UsdGeom.Tokens.invisible)
        values = [imageable.ComputeVisibility(t) != UsdGeom.Tokens.invisible for t in self.frames]
        return Track.sampled(self.frames, np.array(values, dtype=bool), HELD)

    # -- geometry ------------------------------------------------------------------------------
    def add_gprim(self, prim: Usd.Prim, type_name: str) -> None:
        where = str(prim.GetPath())
        gprim = UsdGeom.Gprim(prim)
        transform = self.world_track(prim)
        if not np.any(np.linalg.det(transform.values[..., :3, :3])):
            self.warnings.append(f"{where}: scaled to 0 on an axis at every time: nothing to draw, skipped")
            return
        key: tuple
        if prim.IsA(UsdGeom.Mesh):
            key = ("mesh", where)
            make = lambda: self.read_mesh(prim)
        else:
            builder = _IMPLICIT.get(type_name)
            if builder is None:
                self.warn_unsupported(prim, type_name)
                return
            params = self.shape_params(prim)
            if params is None:
                return
            key = (type_name, tuple(sorted((k, str(v)) for k, v in params.items())))
            make = lambda: builder(where, params)
        if key not in self.mesh_index:
            mesh = make()
            if mesh is None:
                return
            if not fits_float32(mesh.points):
                raise SceneError(f"{type_name} is too large: points are 32-bit floats, at most 3.4e38",
                                 file=self.file, where=where, hint="author a smaller size")
            self.mesh_index[key] = len(self.scene.meshes)
            self.scene.meshes.append(mesh)
        cast = True
        for name in ("primvars:luces:castShadows", "primvars:ri:attributes:visibility:transmission"):
            attr = prim.GetAttribute(name)
            if attr and attr.HasValue() and not attr.Get():
                cast = False
        double_sided = bool(gprim.GetDoubleSidedAttr().Get())
        self.scene.instances.append(Instance(
            path=where, mesh=self.mesh_index[key], material=self.material_for(prim),
            transform=transform, visible=self.visibility_track(prim),
            double_sided=double_sided, cast_shadows=cast))

    def shape_params(self, prim: Usd.Prim) -> dict[str, Any] | None:
        """An implicit prim's size, radius, height, width, length (finite numbers) and axis; None,
        with a warning, when a size is zero or negative (nothing to draw)."""
        where = str(prim.GetPath())
        params: dict[str, Any] = {}
        for name in ("size", "radius", "height", "width", "length", "axis"):
            attr = prim.GetAttribute(name)
            value = attr.Get() if attr else None
            if value is None:
                continue
            if name == "axis":
                if str(value) not in shapes.AXES:
                    raise SceneError(f"attribute axis is {_short(value)}, not X, Y or Z", file=self.file,
                                     where=where, hint="author axis = \"X\", \"Y\" or \"Z\"")
            elif not inputs.is_number(value):
                raise SceneError(f"attribute {name} is {_short(value)}, not a number", file=self.file, where=where,
                                 hint="author a double")
            elif not math.isfinite(value):
                raise SceneError(f"attribute {name} holds NaN or inf", file=self.file, where=where,
                                 hint="author finite values")
            elif value <= 0:
                self.warnings.append(f"{where}: {name} is {value:g}, not above 0: nothing to draw, skipped")
                return None
            params[name] = value
        return params

    def read_mesh(self, prim: Usd.Prim) -> Mesh | None:
        where = str(prim.GetPath())
        mesh = UsdGeom.Mesh(prim)
        if mesh.GetPointsAttr().GetNumTimeSamples() > 1:
            self.warnings.append(f"{where}: animated points are not supported yet; using the first sample")
        points = np.asarray(mesh.GetPointsAttr().Get(Usd.TimeCode.EarliestTime()) or [], dtype=np.float64)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
        self._finite(points, where, "points")
        if len(points) == 0 or len(counts) == 0:
            self.warnings.append(f"{where}: mesh has no points or faces, skipped")
            return None
        problem = topology_problem(len(points), counts, indices)
        if problem is not None:
            self.warnings.append(f"{where}: {problem}; mesh skipped")
            return None
        normals, interpolation = self.read_normals(prim, mesh)
        left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
        smooth = mesh.GetSubdivisionSchemeAttr().Get() != UsdGeom.Tokens.none
        result, notes = build_mesh(where, points, counts, indices, normals=normals,
                                   interpolation=interpolation, left_handed=left, smooth=smooth)
        self.warnings.extend(f"{where}: {note}" for note in notes)
        if len(result.triangles) == 0:
            self.warnings.append(f"{where}: mesh has no non-degenerate triangles, skipped")
            return None
        return result

    def read_normals(self, prim: Usd.Prim, mesh: UsdGeom.Mesh) -> tuple[np.ndarray | None, str]:
        """(normals, interpolation) of the primvar or the attribute; None (computed normals, with a
        warning) where they cannot be used."""
        where = str(prim.GetPath())
        primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
        if primvar and primvar.HasAuthoredValue():
            if primvar.GetElementSize() != 1:
                self.warnings.append(f"{where}: primvars:normals has elementSize {primvar.GetElementSize()}, "
                                     "not 1; computing normals instead")
                return None, "vertex"
            values = primvar.Get(Usd.TimeCode.EarliestTime())
            values = np.asarray(values if values is not None else [], dtype=np.float64).reshape(-1, 3)
            if primvar.IsIndexed():
                index = np.asarray(primvar.GetIndices(Usd.TimeCode.EarliestTime()), dtype=np.int64)
                bad = (index < 0) | (index >= len(values))
                if np.any(bad):
                    self.warnings.append(f"{where}: primvars:normals:indices: index {int(index[np.argmax(bad)])} is "
                                         f"outside the {len(values)} normals; computing normals instead")
                    return None, "vertex"
                values = values[index]
            normals, interpolation = values, primvar.GetInterpolation()
        elif mesh.GetNormalsAttr().HasAuthoredValue():
            normals = np.asarray(mesh.GetNormalsAttr().Get(Usd.TimeCode.EarliestTime()), dtype=np.float64)
            interpolation = mesh.GetNormalsInterpolation()
        else:
            return None, "vertex"
        self._finite(normals, where, "normals")
        return normals, interpolation

    # -- materials -----------------------------------------------------------------------------
    def material_for(self, prim: Usd.Prim) -> int:
        binding = UsdShade.MaterialBindingAPI(prim)
        material, _ = binding.ComputeBoundMaterial()
        if not material:
            targets = binding.GetDirectBindingRel().GetTargets() if binding.GetDirectBindingRel() else []
            if targets:
                self.warnings.append(f"{prim.GetPath()}: material:binding targets {targets[0]}, which is not a "
                                     "Material prim on the stage; using the default material")
            return 0
        key = str(material.GetPath())
        if key not in self.material_index:
            self.material_index[key] = len(self.scene.materials)
            self.scene.materials.append(self.read_material(material))
            self.scene.materials[-1].shaders = read_bindings(material.GetPrim(), (SURFACE,), self.start, self.file)
        return self.material_index[key]

    def read_material(self, material: UsdShade.Material) -> Material:
        out = Material(name=str(material.GetPath()))
        shader = material.ComputeSurfaceSource()[0]
        if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
            self.warnings.append(f"{material.GetPath()}: no UsdPreviewSurface surface, using the default material")
            return out

        def unconnected(prim: Usd.Prim, name: str) -> Usd.Attribute | None:
            inp = shader.GetInput(name.removeprefix("inputs:"))
            if not inp:
                return None
            if inp.HasConnectedSource():
                self.warnings.append(f"{shader.GetPath()}: {name} is connected (texture); using its default value")
                return None
            return inp.GetAttr()

        self.read_inputs(shader.GetPrim(), "material", out, attribute=unconnected)
        return out

    # -- cameras -------------------------------------------------------------------------------
    def add_camera(self, prim: Usd.Prim) -> None:
        where = str(prim.GetPath())
        clip = UsdGeom.Camera(prim).GetClippingRangeAttr().Get()
        clip = (1.0, 1e6) if clip is None else clip
        if not (len(clip) == 2 and all(inputs.is_number(c) and math.isfinite(c) for c in clip)
                and 0.0 < clip[0] < clip[1]):
            raise SceneError(f"attribute clippingRange is {_short(clip)}, not 0 < near < far", file=self.file,
                             where=where, hint="author a positive near distance below the far one, e.g. (0.1, 10000)")
        cam = Camera(path=where, transform=self.world_track(prim, rigid=True),
                     near=float(clip[0]) * self.mpu, far=float(clip[1]) * self.mpu)
        self.read_inputs(prim, "camera", cam)
        self.scene.cameras.append(cam)

    def choose_camera(self, scene: Scene) -> None:
        if self.camera_path is not None:
            chosen = scene.camera(self.camera_path)
            scene.cameras.remove(chosen)
            scene.cameras.insert(0, chosen)
            return
        if scene.cameras:
            return
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for inst in scene.instances:
            pts = scene.meshes[inst.mesh].points
            m = np.asarray(inst.transform.at(self.start))
            world = pts @ m[:3, :3].T + m[:3, 3]
            lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
        centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
        fov = math.radians(40.0)
        dist = radius / math.sin(fov / 2)
        eye = centre + dist * np.array([0.0, 0.5, 1.0]) / math.sqrt(1.25)
        vertical = 2 * 50.0 * math.tan(fov / 2)
        scene.cameras.append(Camera(path="/__luces_framing_camera", transform=Track.constant(look_at(eye, centre)),
                                    focal_length=Track.constant(50.0), vertical_aperture=Track.constant(vertical),
                                    horizontal_aperture=Track.constant(vertical * 16 / 9),
                                    near=dist * 1e-3, far=dist * 4))
        self.warnings.append("the stage has no camera: using a framing camera looking at the whole scene")

    # -- lights --------------------------------------------------------------------------------
    def add_light(self, prim: Usd.Prim, type_name: str) -> None:
        kind = _LIGHT_KINDS.get(type_name)
        where = str(prim.GetPath())
        if kind is None:
            self.warn_unsupported(prim, type_name or "light")
            return
        api = UsdLux.LightAPI(prim)
        light = Light(path=where, kind=kind, transform=self.world_track(prim, rigid=True),
                      visible=self.visibility_track(prim))
        self.read_inputs(prim, kind, light, light.shadow)
        light.shadow_link = self.read_shadow_link(api)
        light.shaders = read_bindings(prim, (LIGHT, SHADOW_FILTER), self.start, self.file)
        self.warn_unapplied_light_parts(prim, api)
        if kind == DOME:
            light.dome = self.read_dome(prim)
        self.scene.lights.append(light)

    def read_dome(self, prim: Usd.Prim) -> DomeSettings:
        """Texture, pole axis and the ``luces:sh:*`` settings of a DomeLight."""
        from ..lighting import envmap, sh

        where = str(prim.GetPath())
        dome = DomeSettings()

        def value(name: str, default: Any = None) -> Any:
            attr = self.input_attribute(prim, name, inputs.pre_2102_name(name))
            return attr.Get() if attr and attr.HasValue() else default

        asset = value("inputs:texture:file")
        if asset is not None and asset.path:
            resolved = asset.resolvedPath or str(Path(prim.GetStage().GetRootLayer().realPath).parent / asset.path)
            dome.texture = resolved
            dome.texture_format = str(value("inputs:texture:format", "automatic"))
            if dome.texture_format not in envmap.FORMATS:
                raise SceneError(f"inputs:texture:format is {dome.texture_format!r}, not a UsdLux map format",
                                 file=self.file, where=where, hint=f"author one of {', '.join(envmap.FORMATS)}")
        dome.pole_axis = str(value("poleAxis", "scene"))
        coefficients = value("luces:sh:coefficients")
        preset = value("luces:sh:preset")
        if coefficients is not None:
            dome.coefficients = sh.coefficients_from_list(np.asarray(coefficients), where=where, file=self.file)
        elif preset:
            dome.coefficients = sh.preset(str(preset), where=where, file=self.file)
        order = int(value("luces:sh:order", 2))
        if not 0 <= order <= sh.MAX_ORDER:
            raise SceneError(f"luces:sh:order {order} is outside 0..{sh.MAX_ORDER}", file=self.file, where=where,
                             hint="2 (9 coefficients) is the default")
        dome.order = sh.order_of(dome.coefficients) if dome.coefficients is not None else order
        dome.extract_sun = bool(value("luces:sh:extractSun", False))
        dome.shadowed = bool(value("luces:sh:shadowed", False))
        dome.per_vertex = bool(value("luces:sh:perVertex", False))
        return dome

    def warn_unapplied_light_parts(self, prim: Usd.Prim, api: UsdLux.LightAPI) -> None:
        """One warning per kind for what a light says that Luces does not apply: light linking,
        IES profiles, light filters."""
        where = str(prim.GetPath())
        if _collection_links(api.GetLightLinkCollectionAPI()) is not None:
            self.warn_once("lightLink", f"{where}: collection:lightLink is not applied: every light lights every "
                                        "geometry (shadow linking, collection:shadowLink, is)")
        ies = self.input_attribute(prim, "inputs:shaping:ies:file", inputs.pre_2102_name("inputs:shaping:ies:file"))
        asset = ies.Get() if ies and ies.HasAuthoredValue() else None
        if asset is not None and asset.path:
            self.warn_once("ies", f"{where}: IES profiles are not applied (inputs:shaping:ies:file "
                                  f"{Path(asset.path).name}): the light emits as its cone and focus say")
        filters = api.GetFiltersRel()
        if filters and filters.GetTargets():
            self.warn_once("LightFilter", f"{where}: light:filters {filters.GetTargets()[0]} is not applied: "
                                          "LightFilter prims are not supported, the light is unfiltered")

    def read_shadow_link(self, api: UsdLux.LightAPI) -> tuple | None:
        """collection:shadowLink as (includes, excludes, includeRoot); None when it links everything."""
        return _collection_links(api.GetShadowLinkCollectionAPI())


def _collection_links(collection: Usd.CollectionAPI) -> tuple | None:
    """A light's linking collection as (includes, excludes, includeRoot); None when it links
    everything (UsdLux's default: includeRoot true, nothing excluded)."""
    root_attr = collection.GetIncludeRootAttr()
    include_root = bool(root_attr.Get()) if root_attr and root_attr.HasValue() else True
    includes = tuple(str(p) for p in collection.GetIncludesRel().GetTargets()) if collection.GetIncludesRel() else ()
    excludes = tuple(str(p) for p in collection.GetExcludesRel().GetTargets()) if collection.GetExcludesRel() else ()
    if include_root and not excludes:
        return None
    return includes, excludes, include_root


_TF_ERROR = re.compile(r"Error in '[^']*' at line \d+ in file [^:]* : '(.*)'$")
_NAMESPACE = re.compile(r"pxrInternal\w*::")
_ANON_LAYER = re.compile(r",?@anon:[^@]*@")


@contextmanager
def usd_diagnostics_to_log() -> Iterator[None]:
    """USD prints its diagnostics (composition warnings, C++ error locations) on the process's
    stderr from C++; they are caught at the file descriptor, for every usd-core version, and go to
    the debug log (``--debug``), since the loader reports each problem as one located line itself."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            for line in caught.read().decode("utf-8", "replace").splitlines():
                if line.strip():
                    log.debug("USD: %s", line.strip())


def _usd_reason(text: str, filename: str) -> str:
    """The part of a USD error that points into the user's file, without USD's C++ locations and
    namespaces: one line."""
    messages = []
    for ln in (ln.strip() for ln in text.splitlines()):
        match = _TF_ERROR.match(ln)
        if match or ln:
            messages.append(_NAMESPACE.sub("", match.group(1) if match else ln))
    for message in messages:
        at = message.find(filename + ":")
        if at >= 0:
            return message[at:]
    return messages[0] if messages else "unknown error"


def _composition_text(text: str) -> str:
    """A Pcp composition error as one line, without the stage's anonymous session layer."""
    return " ".join(_ANON_LAYER.sub("", text).split())


def _short(value: Any) -> str:
    """A value as a message shows it: repr, cut to one short line."""
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _axis(params: dict) -> str:
    return str(params.get("axis", "Z"))


_IMPLICIT: dict[str, Callable[[str, dict], Mesh]] = {
    "Sphere": lambda name, p: shapes.sphere(float(p.get("radius", 1.0)), name=name),
    "Cube": lambda name, p: shapes.cube(float(p.get("size", 2.0)), name=name),
    "Cylinder": lambda name, p: shapes.cylinder(float(p.get("radius", 1.0)), float(p.get("height", 2.0)),
                                                _axis(p), name=name),
    "Cone": lambda name, p: shapes.cone(float(p.get("radius", 1.0)), float(p.get("height", 2.0)), _axis(p),
                                        name=name),
    "Capsule": lambda name, p: shapes.capsule(float(p.get("radius", 0.5)), float(p.get("height", 1.0)),
                                              _axis(p), name=name),
    "Plane": lambda name, p: shapes.plane(float(p.get("width", 2.0)), float(p.get("length", 2.0)), _axis(p),
                                          name=name),
}
