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
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
from pxr import Gf, Tf, Usd, UsdGeom, UsdLux, UsdShade

from ..errors import SceneError
from ..frames import MAX_FRAMES
from ..lighting import emission_texture
from ..lighting.mesh_lights import mesh_emitters
from ..limits import MAX_MESH_LIGHT_EMITTERS
from ..scene import (CYLINDER, DISK, DISTANT, DOME, PHONG, RECT, SPHERE, BLINN_PHONG, Camera, DomeSettings,
                     IesSettings, Instance, InstanceGroup, Light, Material, Mesh, Scene, Track)
from ..scene import inputs, shapes
from ..scene.model import TEXTURED_INPUTS, Link, collection_link
from ..scene.camera import ORTHOGRAPHIC, framing_camera
from ..scene.meshprep import build_mesh, fits_float32, flatten_primvar, topology_problem
from ..scene.track import HELD, LINEAR
from ..usershaders import LIGHT, SHADOW_FILTER, SURFACE
from .usd_shaders import read_bindings
from .usd_textures import TextureReader, value_source

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
_LIGHT_KINDS = {"DistantLight": DISTANT, "SphereLight": SPHERE, "RectLight": RECT, "DiskLight": DISK,
                "CylinderLight": CYLINDER, "DomeLight": DOME}
_RENDERED_PURPOSES = (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)
# Render contexts of surface outputs (outputs:<context>:surface) and the material types they name.
_RENDER_CONTEXTS = {"mtlx": "MaterialX", "mdl": "MDL", "arnold": "Arnold", "ri": "RenderMan"}
_IGNORED_TYPES = {"", "Xform", "Scope", "Material", "Shader", "NodeGraph", "GeomSubset", "Camera",
                  "RenderSettings", "RenderProduct", "RenderVar"}
# Applied light schemas that make geometry emit and Luces does not apply: the geometry is drawn plain.
_EMITTING_APIS = ("VolumeLightAPI",)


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
        self.material_kinds: set[str] = set()  # non-UsdPreviewSurface material types warned about
        self.subdivided: list[tuple[str, str]] = []  # (mesh, subdivisionScheme) drawn as the control cage
        self.prototype_cache: dict[Any, list] = {}
        self.textures = TextureReader(self.file, strict, self.warnings)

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
        self.material_index: dict[str, int | None] = {}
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

        if self.subdivided:
            where, scheme = self.subdivided[0]
            others = f" (and {len(self.subdivided) - 1} other subdivision meshes)" if len(self.subdivided) > 1 else ""
            self.warnings.append(f"{where}: subdivisionScheme {scheme}: drawn as the control cage with smooth normals, "
                                 f"not refined, as Storm draws at its default refinement level 0{others}")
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
        if prim.IsA(UsdGeom.Gprim) and prim.HasAPI(UsdLux.MeshLightAPI):
            if self.add_gprim(prim, type_name):
                self.add_mesh_light(prim)
        elif prim.IsA(UsdGeom.Gprim) and prim.HasAPI(UsdLux.LightAPI):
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
        elif prim.IsA(UsdGeom.PointInstancer):
            self.add_instancer(prim)
            return False  # the prototypes are drawn through the instancer only
        elif type_name not in _IGNORED_TYPES and not prim.IsA(UsdGeom.Xformable) and type_name:
            self.warn_unsupported(prim, type_name)
        return True

    def _layer_settings(self, stage: Usd.Stage, scene: Scene) -> None:
        data = stage.GetRootLayer().customLayerData or {}
        model = data.get("luces:specularModel", BLINN_PHONG)
        if model not in (BLINN_PHONG, PHONG):
            raise SceneError(f"luces:specularModel is {model!r}", file=self.file, where="customLayerData",
                             hint="use 'blinn-phong' or 'phong'")
        scene.specular_model = model
        for key, name in (("luces:supersample", "supersample"), ("luces:msaa", "msaa"),
                          ("luces:shadowBudget", "shadow_budget_mib")):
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
            if row.group == "ies":
                continue  # read_ies: a file to resolve and parse
            attr = attribute(prim, row.usd) if attribute else self.input_attribute(prim, row.usd, row.pre_2102)
            if not attr:
                continue
            owner = shadow if row.in_shadow else target
            if not row.animated:
                value = attr.Get() if attr.HasValue() else None
                if value is not None:
                    value = inputs.check_setting(row, value, file=self.file, where=where, mpu=self.mpu)
                    setattr(owner, row.scene_name, self.asset_path(attr) if row.type == inputs.ASSET else value)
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

    def asset_path(self, attr: Usd.Attribute) -> str:
        """An asset attribute's file: as USD resolved it, else relative to the stage's file; "" none."""
        asset = attr.Get()
        if not asset or not asset.path:
            return ""
        return asset.resolvedPath or str(Path(self.file).parent / asset.path)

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
    def add_gprim(self, prim: Usd.Prim, type_name: str) -> bool:
        """Add the gprim as an Instance; False (with a warning) when there is nothing to draw."""
        where = str(prim.GetPath())
        transform = self.world_track(prim)
        if not np.any(np.linalg.det(transform.values[..., :3, :3])):
            self.warnings.append(f"{where}: scaled to 0 on an axis at every time: nothing to draw, skipped")
            return False
        piece = self.read_gprim(prim, type_name)
        if piece is not None:
            self.scene.instances.append(replace(piece, transform=transform, visible=self.visibility_track(prim)))
        return piece is not None

    def add_mesh_light(self, prim: Usd.Prim) -> None:
        """A MeshLightAPI gprim (just added as the last Instance) also emits: as rect lights over its
        flat patches (renderer/lighting/mesh_lights.py), which its own surface does not shadow, and
        its surface shows their radiance (Material.emitted_by)."""
        where = str(prim.GetPath())
        instance = self.scene.instances[-1]
        emitters, facets = mesh_emitters(self.scene.meshes[instance.mesh], MAX_MESH_LIGHT_EMITTERS)
        if not emitters:
            self.warnings.append(f"{where}: MeshLightAPI on a mesh with no area: it emits nothing")
            return
        if facets > len(emitters):
            self.warn_once("MeshLightAPI merged", f"{where}: MeshLightAPI emission of {facets} flat facets is "
                                                  f"merged into {len(emitters)} rect emitters (and likewise for "
                                                  "others); split the mesh for a closer fit")
        api = UsdLux.LightAPI(prim)
        base = Light(path=where, kind=RECT, transform=instance.transform, visible=instance.visible)
        self.read_inputs(prim, RECT, base, base.shadow)
        # its surface holds the emitters: neither shadowed nor lit by them (it is their light)
        base.shadow_link = _excluding(_collection_links(api.GetShadowLinkCollectionAPI()), where)
        base.light_link = _excluding(_collection_links(api.GetLightLinkCollectionAPI()), where)
        self.warn_unapplied_light_parts(prim, api)
        total = sum(e.area for e in emitters)
        transform = base.transform
        for k, emitter in enumerate(emitters):
            scale = emitter.area / total if base.normalize else 1.0  # normalize spreads J over the whole mesh
            self.scene.lights.append(replace(
                base, path=where if len(emitters) == 1 else f"{where}:emitter{k}",
                transform=Track.sampled(transform.times, transform.values @ emitter.frame, transform.interpolation),
                width=Track.constant(emitter.width), height=Track.constant(emitter.height),
                intensity=Track.sampled(base.intensity.times, base.intensity.values * scale,
                                        base.intensity.interpolation)))
        emitted_by = self.scene.lights[-1].path

        def emitting(index: int) -> int:
            self.scene.materials.append(replace(self.scene.materials[index], emitted_by=emitted_by))
            return len(self.scene.materials) - 1
        self.scene.instances[-1] = replace(instance, material=emitting(instance.material),
                                           part_materials=tuple(emitting(m) for m in instance.part_materials))

    def read_gprim(self, prim: Usd.Prim, type_name: str) -> Instance | None:
        """The mesh (uploaded once), materials and flags of a gprim, as an Instance still to be
        placed (its transform and visibility are the traversal's or a PointInstancer's); None,
        with a warning, when there is nothing to draw."""
        where = str(prim.GetPath())
        part_materials: tuple[int, ...] = ()
        if prim.IsA(UsdGeom.Mesh):
            read = self.read_mesh(prim)
            if read is None:
                return None
            mesh, materials = read
            self._check_range(mesh, type_name, where)
            mesh_id = len(self.scene.meshes)
            self.scene.meshes.append(mesh)
            material, part_materials = materials[0], (materials if mesh.parts else ())
        else:
            builder = _IMPLICIT.get(type_name)
            if builder is None:
                self.warn_unsupported(prim, type_name)
                return None
            params = self.shape_params(prim)
            if params is None:
                return None
            key = (type_name, tuple(sorted((k, str(v)) for k, v in params.items())))
            if key not in self.mesh_index:
                mesh = builder(where, params)
                self._check_range(mesh, type_name, where)
                self.mesh_index[key] = len(self.scene.meshes)
                self.scene.meshes.append(mesh)
            mesh_id = self.mesh_index[key]
            material = self.bound_material(prim)
            if material is None:
                colour = self.display_color(prim, 0, None)
                material = 0 if colour is None else self.display_material(colour[0][0])
        cast = True
        for name in ("primvars:luces:castShadows", "primvars:ri:attributes:visibility:transmission"):
            attr = prim.GetAttribute(name)
            if attr and attr.HasValue() and not attr.Get():
                cast = False
        return Instance(path=where, mesh=mesh_id, material=material, transform=Track.constant(np.eye(4)),
                        double_sided=bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get()), cast_shadows=cast,
                        part_materials=part_materials)

    def _check_range(self, mesh: Mesh, type_name: str, where: str) -> None:
        if not fits_float32(mesh.points):
            raise SceneError(f"{type_name} is too large: points are 32-bit floats, at most 3.4e38",
                             file=self.file, where=where, hint="author a smaller size")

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

    def read_mesh(self, prim: Usd.Prim) -> tuple[Mesh, tuple[int, ...]] | None:
        """The mesh and the material of each of its parts (part 0: the faces no GeomSubset binds);
        None, with a warning, when it cannot be drawn."""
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
        normals, interpolation = self.read_normals(prim, mesh, len(points), counts)
        left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
        scheme = mesh.GetSubdivisionSchemeAttr().Get()
        smooth = scheme != UsdGeom.Tokens.none
        if smooth:
            self.subdivided.append((where, str(scheme)))

        face_parts, materials = self.read_subsets(prim, len(counts))
        shown = np.array([m is None for m in materials])  # parts drawn with displayColor
        colour = self.display_color(prim, len(points), counts) if shown.any() else None
        colors = color_faces = None
        if colour is None:
            display = 0
        elif colour[1] == "constant":
            display = self.display_material(colour[0][0])
        else:
            display = self.display_material((1.0, 1.0, 1.0))  # the vertex colours are the diffuse colour
            colors = colour[0]
            color_faces = None if shown.all() else shown[face_parts]
        resolved = tuple(display if m is None else m for m in materials)
        uvs, uv_interpolation = self.texture_coordinates(prim, resolved, len(points), counts)
        result, notes = build_mesh(where, points, counts, indices, normals=normals, interpolation=interpolation,
                                   left_handed=left, smooth=smooth, colors=colors,
                                   color_interpolation=colour[1] if colour else "vertex", color_faces=color_faces,
                                   face_parts=face_parts if len(materials) > 1 else None, part_count=len(materials),
                                   uvs=uvs, uv_interpolation=uv_interpolation)
        self.warnings.extend(f"{where}: {note}" for note in notes)
        if len(result.triangles) == 0:
            self.warnings.append(f"{where}: mesh has no non-degenerate triangles, skipped")
            return None
        return result, resolved

    def texture_coordinates(self, prim: Usd.Prim, materials: tuple[int, ...], n_points: int,
                            counts: np.ndarray) -> tuple[np.ndarray | None, str]:
        """(uvs, interpolation) of the primvar the mesh's textured materials read (their
        UsdPrimvarReader_float2 varname); (None, ...) where no texture reads any. One primvar per
        mesh: where materials name different ones the first is used, with a warning."""
        names = [t.primvar for m in materials for t in self.scene.materials[m].textures.values()]
        if not names:
            return None, "vertex"
        where = str(prim.GetPath())
        if len(set(names)) > 1:
            self.warnings.append(f"{where}: its textures read primvars {', '.join(sorted(set(names)))}; one set of "
                                 f"texture coordinates per mesh is drawn: {names[0]}")
        found = self.read_primvar(prim, names[0], 2, n_points, counts)
        if found is None:
            self.warnings.append(f"{where}: textured, but has no usable primvars:{names[0]} (texture "
                                 "coordinates): textures are read at st = (0, 0)")
            return np.zeros((1, 2)), "constant"
        return found

    def read_subsets(self, prim: Usd.Prim, n_faces: int) -> tuple[np.ndarray, list[int | None]]:
        """(part of each face, material of each part): part 0 is the mesh's own binding, part k
        that of its k-th GeomSubset of familyName "materialBind" (None: displayColor is drawn)."""
        face_parts = np.zeros(n_faces, dtype=np.int64)
        materials = [self.bound_material(prim)]
        for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
            where = str(subset.GetPath())
            element = subset.GetElementTypeAttr().Get()
            if element != UsdGeom.Tokens.face:
                self.warnings.append(f"{where}: GeomSubset elementType {element!r} is not face; subset ignored")
                continue
            faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
            bad = (faces < 0) | (faces >= n_faces)
            if np.any(bad):
                raise SceneError(f"GeomSubset indices: face {int(faces[np.argmax(bad)])} is outside the mesh's "
                                 f"{n_faces} faces", file=self.file, where=where,
                                 hint=f"list face numbers 0..{n_faces - 1} of {prim.GetPath()}")
            taken = faces[face_parts[faces] != 0]
            if len(taken):
                self.warnings.append(f"{where}: face {int(taken[0])} is in an earlier materialBind GeomSubset too; "
                                     "the earlier subset's material is used there")
            part = len(materials)
            free = faces[face_parts[faces] == 0]
            face_parts[free] = part
            materials.append(self.bound_material(subset.GetPrim()))
        return face_parts, materials

    def read_primvar(self, prim: Usd.Prim, name: str, width: int, n_points: int,
                     counts: np.ndarray | None) -> tuple[np.ndarray, str] | None:
        """(one ``width``-vector per element, interpolation) of primvars:``name``, indices and
        elementSize applied; None when it is not authored, or (with a located warning naming the
        prim, the primvar and the count its interpolation needs) when it cannot be used.
        ``counts`` None: an implicit prim, which takes constant primvars only."""
        primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
        if not primvar or not primvar.HasAuthoredValue():
            return None
        where, time = str(prim.GetPath()), Usd.TimeCode.EarliestTime()
        values = primvar.Get(time)
        if values is None:
            return None
        values = np.asarray(values, dtype=np.float64)
        if not primvar.GetTypeName().isArray:
            values = values.reshape(1, -1)
        self._finite(values, where, primvar.GetName())
        interpolation = primvar.GetInterpolation()
        if counts is None and interpolation != UsdGeom.Tokens.constant:
            self.warnings.append(f"{where}: {primvar.GetName()} has {interpolation} interpolation, but an implicit "
                                 f"{prim.GetTypeName()} takes constant primvars only; primvar ignored")
            return None
        indices = primvar.GetIndices(time) if primvar.IsIndexed() else None
        flat, problem = flatten_primvar(values, indices, primvar.GetElementSize(), interpolation, width, n_points,
                                        counts if counts is not None else np.zeros(0, dtype=np.int64))
        if problem is not None:
            self.warnings.append(f"{where}: {primvar.GetName()} {problem}; primvar ignored")
            return None
        return flat, interpolation

    def read_normals(self, prim: Usd.Prim, mesh: UsdGeom.Mesh, n_points: int,
                     counts: np.ndarray) -> tuple[np.ndarray | None, str]:
        """(normals, interpolation) of the primvar, else of the attribute; None (computed normals)
        where neither is authored or usable (with a located warning)."""
        found = self.read_primvar(prim, "normals", 3, n_points, counts)
        if found is not None:
            return found
        attr = mesh.GetNormalsAttr()
        if UsdGeom.PrimvarsAPI(prim).HasPrimvar("primvars:normals") or not attr.HasAuthoredValue():
            return None, "vertex"
        where = str(prim.GetPath())
        values = self._finite(np.asarray(attr.Get(Usd.TimeCode.EarliestTime()), dtype=np.float64), where, "normals")
        normals, problem = flatten_primvar(values, None, 1, mesh.GetNormalsInterpolation(), 3, n_points, counts)
        if problem is not None:
            self.warnings.append(f"{where}: normals {problem}; computing normals instead")
        return normals, mesh.GetNormalsInterpolation()

    def display_color(self, prim: Usd.Prim, n_points: int,
                      counts: np.ndarray | None) -> tuple[np.ndarray, str] | None:
        """primvars:displayColor (clamped to >= 0, as a diffuse colour) and its interpolation, or
        None; displayOpacity is checked like it, and drawn opaque (Luces has no transparency)."""
        opacity = self.read_primvar(prim, "displayOpacity", 1, n_points, counts)
        if opacity is not None and np.any(opacity[0] < 1.0) and "displayOpacity" not in self.unsupported:
            self.unsupported.add("displayOpacity")
            self.warnings.append(f"{prim.GetPath()}: primvars:displayOpacity below 1 is drawn opaque: Luces has no "
                                 "transparency (and any other prims' displayOpacity)")
        colour = self.read_primvar(prim, "displayColor", 3, n_points, counts)
        if colour is not None and np.any(colour[0] < 0.0):
            self.warnings.append(f"{prim.GetPath()}: primvars:displayColor holds negative values, drawn as 0")
            colour = (np.maximum(colour[0], 0.0), colour[1])
        return colour

    def display_material(self, rgb: Any) -> int:
        """The material of a displayColor: the default material with that diffuse colour."""
        colour = tuple(float(c) for c in rgb)
        key = f"displayColor{colour}"
        if key not in self.material_index:
            self.material_index[key] = len(self.scene.materials)
            self.scene.materials.append(Material(name=key, diffuse_color=Track.constant(np.array(colour))))
        return self.material_index[key]

    # -- point instancers ----------------------------------------------------------------------
    def add_instancer(self, prim: Usd.Prim) -> None:
        """Each instance of each prototype's gprims becomes a scene instance, placed as
        UsdGeom.PointInstancer.ComputeInstanceTransformsAtTime places it (positions, orientations,
        scales, velocities; nested instancers inside), hidden where invisibleIds or inactiveIds say.
        The instances of one prototype gprim form an InstanceGroup, drawn in one instanced call."""
        path = str(prim.GetPath())
        animated = self._instancer_animated(prim) or self.world_track(prim).is_animated
        times = [float(t) for t in self.frames] if animated else [float(self.start)]
        world = np.array([self._world_at(prim, t) for t in times])
        groups: dict[tuple, list[int]] = {}  # what one draw call shares -> the scene instances drawn with it
        for n, (piece, mats, visible) in enumerate(self.instanced_pieces(prim, times)):
            placed = world @ mats
            if not fits_float32(placed):
                raise SceneError("instance transforms are past 32-bit float range, at most 3.4e38", file=self.file,
                                 where=path, hint="author smaller positions or scales")
            transform = Track.sampled(self.frames, placed) if animated else Track.constant(placed[0])
            shown = Track.sampled(self.frames, visible, HELD) if animated else Track.constant(bool(visible[0]))
            key = (piece.mesh, piece.material, piece.part_materials, piece.double_sided, piece.cast_shadows)
            groups.setdefault(key, []).append(len(self.scene.instances))
            self.scene.instances.append(replace(piece, path=f"{path}/instance{n}/{Path(piece.path).name}",
                                                transform=transform, visible=shown))
        self.scene.instance_groups += [InstanceGroup(path, tuple(members)) for members in groups.values()
                                       if len(members) > 1]

    def _world_at(self, prim: Usd.Prim, t: Any) -> np.ndarray:
        self.xform_cache.SetTime(t)
        return self.to_world @ _matrix(self.xform_cache.GetLocalToWorldTransform(prim))

    def _instancer_animated(self, prim: Usd.Prim) -> bool:
        """Whether this instancer, or one nested in its prototypes, changes over time."""
        for p in Usd.PrimRange(prim, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
            if p.IsA(UsdGeom.PointInstancer):
                if any(a.GetNumTimeSamples() > 0 for a in p.GetAttributes()):  # one sample and velocities move
                    return True
                protos = UsdGeom.PointInstancer(p).GetPrototypesRel().GetTargets()
                if any(self._instancer_animated(self.stage.GetPrimAtPath(t)) for t in protos
                       if self.stage.GetPrimAtPath(t) and not t.HasPrefix(p.GetPath())):
                    return True
        return False

    def instanced_pieces(self, prim: Usd.Prim, times: list) -> list[tuple[Instance, np.ndarray, np.ndarray]]:
        """(gprim, (times, 4, 4) instancer-local matrices, (times,) visibility) of every instance
        of every prototype of the PointInstancer ``prim``."""
        where = str(prim.GetPath())
        instancer = UsdGeom.PointInstancer(prim)
        targets = instancer.GetPrototypesRel().GetTargets()
        prototypes = []
        for target in targets:
            proto = self.stage.GetPrimAtPath(target)
            if not proto:
                raise SceneError(f"prototypes targets {target}, which is not a prim on the stage", file=self.file,
                                 where=where, hint="point prototypes at prims under the instancer")
            prototypes.append(self.subtree_pieces(proto, times))
        first = np.asarray(instancer.GetProtoIndicesAttr().Get(times[0]) or [], dtype=np.int64)
        slots = []  # per time: instance transforms (n, 4, 4) and mask (n,)
        for t in times:
            ids = np.asarray(instancer.GetProtoIndicesAttr().Get(t) or [], dtype=np.int64)
            bad = (ids < 0) | (ids >= len(targets))
            if np.any(bad):
                raise SceneError(f"protoIndices: index {int(ids[np.argmax(bad)])} is outside the {len(targets)} "
                                 "prototypes", file=self.file, where=where,
                                 hint=f"index the prototypes 0..{len(targets) - 1}, or add prototype targets")
            if len(ids) != len(first) or np.any(ids != first):
                self.warnings.append(f"{where}: protoIndices change over time; each instance keeps the prototype "
                                     "of the first frame, and instances beyond it are hidden")
            mats = np.asarray(instancer.ComputeInstanceTransformsAtTime(
                t, t, UsdGeom.PointInstancer.IncludeProtoXform, UsdGeom.PointInstancer.IgnoreMask), dtype=np.float64)
            mask = np.asarray(instancer.ComputeMaskAtTime(t) or [True] * len(mats), dtype=bool)
            self._finite(mats, where, "positions, orientations or scales")
            slots.append((mats.reshape(-1, 4, 4).transpose(0, 2, 1), mask))
        out = []
        for i, proto in enumerate(first):
            mats = np.array([m[i] if i < len(m) else np.eye(4) for m, _ in slots])
            shown = np.array([i < len(k) and bool(k[i]) for _, k in slots])
            for piece, local, visible in prototypes[proto]:
                out.append((piece, mats @ local, shown & visible))
        return out

    def subtree_pieces(self, root: Usd.Prim, times: list) -> list[tuple[Instance, np.ndarray, np.ndarray]]:
        """The gprims under a prototype ``root`` (and the instances of instancers nested there),
        with (times, 4, 4) matrices into the root's space and (times,) visibility."""
        cached = self.prototype_cache.get(root.GetPath())
        if cached is not None:
            return cached
        out = []
        self.xform_cache.SetTime(Usd.TimeCode.EarliestTime())
        it = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
        for prim in it:
            imageable = UsdGeom.Imageable(prim)
            if imageable and (imageable.ComputePurpose() not in _RENDERED_PURPOSES
                              or imageable.ComputeVisibility() == UsdGeom.Tokens.invisible):
                it.PruneChildren()
                continue
            relative = np.eye(4) if prim == root else _matrix(self.xform_cache.ComputeRelativeTransform(prim, root)[0])
            if prim.IsA(UsdGeom.PointInstancer):
                it.PruneChildren()
                out += [(p, relative @ m, v) for p, m, v in self.instanced_pieces(prim, times)]
            elif prim.IsA(UsdGeom.Gprim):
                piece = self.read_gprim(prim, prim.GetTypeName())
                if piece is not None:
                    out.append((piece, np.broadcast_to(relative, (len(times), 4, 4)), np.ones(len(times), bool)))
        self.prototype_cache[root.GetPath()] = out
        return out

    # -- materials -----------------------------------------------------------------------------
    def bound_material(self, prim: Usd.Prim) -> int | None:
        """The index of the UsdPreviewSurface material bound to ``prim`` (a gprim or a GeomSubset);
        None where none is bound or the bound one is another type: displayColor is drawn there,
        as Storm draws it."""
        binding = UsdShade.MaterialBindingAPI(prim)
        material, _ = binding.ComputeBoundMaterial()
        if not material:
            targets = binding.GetDirectBindingRel().GetTargets() if binding.GetDirectBindingRel() else []
            if targets:
                self.warnings.append(f"{prim.GetPath()}: material:binding targets {targets[0]}, which is not a "
                                     "Material prim on the stage; using the default material")
            return None
        key = str(material.GetPath())
        if key not in self.material_index:
            self.material_index[key] = self.read_material(material)
        return self.material_index[key]

    def read_material(self, material: UsdShade.Material) -> int | None:
        """The new material's index; None (with one warning per material type, naming it) for a
        material without a UsdPreviewSurface surface or a Luces surface model (docs/shaders.md)."""
        shaders = read_bindings(material.GetPrim(), (SURFACE,), self.start, self.file)
        shader = material.ComputeSurfaceSource()[0]
        if shaders and (not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface"):
            self.scene.materials.append(Material(name=str(material.GetPath()), shaders=shaders))
            return len(self.scene.materials) - 1
        if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
            kind = _material_kind(material, shader)
            if kind not in self.material_kinds:
                self.material_kinds.add(kind)
                self.warnings.append(f"{material.GetPath()}: {kind} material, not UsdPreviewSurface: drawn with the "
                                     "prim's displayColor where it has one, else the default grey (and any other "
                                     f"{kind} materials)")
            return None
        out = Material(name=str(material.GetPath()))
        connected: dict[str, tuple] = {}

        def unconnected(prim: Usd.Prim, name: str) -> Usd.Attribute | None:
            inp = shader.GetInput(name.removeprefix("inputs:"))
            if not inp:
                return None
            source = value_source(inp)
            if source is not None:
                connected[name.removeprefix("inputs:")] = source
                return None
            return inp.GetAttr()

        self.read_inputs(shader.GetPrim(), "material", out, attribute=unconnected)
        for extra in ("occlusion", "normal"):  # inputs Luces has no constant for: textures only
            inp = shader.GetInput(extra)
            source = value_source(inp) if inp else None
            if source is not None:
                connected[extra] = source
        self.read_textures(shader, out, connected)
        out.shaders = shaders
        self.scene.materials.append(out)
        return len(self.scene.materials) - 1

    def read_textures(self, shader: UsdShade.Shader, out: Material, connected: dict[str, tuple]) -> None:
        """The textures of the connected inputs of ``shader`` into ``out.textures``; an input
        whose texture cannot be drawn takes the texture's fallback (warned, or an error when strict)."""
        by_usd = {usd: field for field, usd in TEXTURED_INPUTS.items()}
        for name, source in connected.items():
            field = by_usd.get(name)
            if field is None:
                self.warnings.append(f"{shader.GetPath()}: inputs:{name} is connected; Luces draws no texture "
                                     "there and uses its value")
                continue
            texture, fallback = self.textures.read(shader, name, source)
            if texture is not None:
                out.textures[field] = texture
                if field == "opacity" and "opacity texture" not in self.unsupported:
                    self.unsupported.add("opacity texture")
                    self.warnings.append(f"{shader.GetPath()}: inputs:opacity is textured; it is read and drawn "
                                         "opaque: Luces has no transparency (and any other opacity textures)")
            elif fallback is None and hasattr(out, field):  # the input's own authored value, if any
                own = shader.GetInput(name).GetAttr()
                self.read_inputs(shader.GetPrim(), "material", out,
                                 attribute=lambda prim, usd, n=name, a=own: a if usd == f"inputs:{n}" else None)
            elif fallback is not None and hasattr(out, field):
                row = next(r for r in inputs.rows_for("material") if r.scene_name == field)
                if row.type == inputs.COLOR:
                    value: Any = fallback if len(fallback) == 3 else fallback * 3
                else:
                    value = fallback[0]
                track = Track.constant(np.asarray(inputs.convert(row, value, self.mpu), dtype=np.float64))
                setattr(out, field, inputs.check(row, track, file=self.file, where=str(shader.GetPath()),
                                                 animated=False, warnings=self.warnings))

    # -- cameras -------------------------------------------------------------------------------
    def add_camera(self, prim: Usd.Prim) -> None:
        where = str(prim.GetPath())
        clip = UsdGeom.Camera(prim).GetClippingRangeAttr().Get()
        clip = (1.0, 1e6) if clip is None else clip
        # a value of another type (bool clippingRange = 1) has no length: refused like a wrong pair
        if not (hasattr(clip, "__len__") and len(clip) == 2
                and all(inputs.is_number(c) and math.isfinite(c) for c in clip)
                and 0.0 < clip[0] < clip[1]):
            raise SceneError(f"attribute clippingRange is {_short(clip)}, not 0 < near < far", file=self.file,
                             where=where, hint="author a positive near distance below the far one, e.g. (0.1, 10000)")
        cam = Camera(path=where, transform=self.world_track(prim, rigid=True),
                     near=float(clip[0]) * self.mpu, far=float(clip[1]) * self.mpu)
        self.read_inputs(prim, "camera", cam)
        if cam.projection == ORTHOGRAPHIC:
            # an orthographic aperture is in tenths of a stage unit (GfCamera): the Scene's in tenths of a metre
            for name in ("horizontal_aperture", "vertical_aperture", "horizontal_aperture_offset",
                         "vertical_aperture_offset"):
                track = getattr(cam, name)
                setattr(cam, name, replace(track, values=track.values * self.mpu))
        self.scene.cameras.append(cam)

    def choose_camera(self, scene: Scene) -> None:
        if self.camera_path is not None:
            chosen = scene.camera(self.camera_path)
            scene.cameras.remove(chosen)
            scene.cameras.insert(0, chosen)
            return
        if scene.cameras:
            return
        scene.cameras.append(framing_camera(scene, self.frames))
        self.warnings.append("the stage has no camera: using a framing camera looking at the whole scene over "
                             "the frame range")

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
        light.ies = self.read_ies(prim, kind)
        if light.texture:
            light.texture = self.emission_texture(light.texture, where)
        light.shadow_link = _collection_links(api.GetShadowLinkCollectionAPI())
        light.light_link = _collection_links(api.GetLightLinkCollectionAPI())
        light.shaders = read_bindings(prim, (LIGHT, SHADOW_FILTER), self.start, self.file)
        self.warn_unapplied_light_parts(prim, api)
        if kind == DOME:
            light.dome = self.read_dome(prim)
        self.scene.lights.append(light)

    def emission_texture(self, path: str, where: str) -> str:
        """A RectLight's texture file if it can be read; else a warning and "" (the rect emits its
        plain colour), or with ``strict`` a SceneError."""
        reason = emission_texture.problem(path)
        if reason is None:
            return path
        if self.strict:
            raise SceneError(f"inputs:texture:file {reason}", file=path, where=where,
                             hint="check the path (relative paths resolve against the layer)")
        self.warnings.append(f"{where}: inputs:texture:file {Path(path).name} {reason}: the rect emits its "
                             "plain colour (--strict makes this an error)")
        return ""

    def read_ies(self, prim: Usd.Prim, kind: str) -> IesSettings | None:
        """ShapingAPI ``shaping:ies:*`` from the table's "ies" rows, the file resolved against the
        layer that authors it and parsed (renderer/lighting/ies.py); None without a file."""
        from ..lighting import ies

        where = str(prim.GetPath())
        values: dict[str, Any] = {}
        for row in inputs.rows_for(kind):
            attr = self.input_attribute(prim, row.usd, row.pre_2102) if row.group == "ies" else None
            if attr and attr.HasValue():
                value = inputs.check_setting(row, attr.Get(), file=self.file, where=where)
                values[row.scene_name] = self.asset_path(attr) if row.type == inputs.ASSET else value
        if not values.get("file"):
            return None
        return IesSettings(**values, profile=ies.load(values["file"], used_by=where))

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
        """One warning per kind for what a light says that Luces does not apply: a DomeLight's
        light linking (its light is ambient and SH, not per draw), IES profiles, light filters."""
        where = str(prim.GetPath())
        if prim.IsA(UsdLux.DomeLight) and _collection_links(api.GetLightLinkCollectionAPI()) is not None:
            self.warn_once("lightLink", f"{where}: collection:lightLink of a DomeLight is not applied: the dome "
                                        "lights every geometry (other lights' links are)")
        ies = self.input_attribute(prim, "inputs:shaping:ies:file", inputs.pre_2102_name("inputs:shaping:ies:file"))
        asset = ies.Get() if ies and ies.HasAuthoredValue() else None
        if asset is not None and asset.path and not prim.IsA(UsdLux.BoundableLightBase):
            self.warn_once("ies", f"{where}: IES profiles shape Sphere, Rect and Disk lights only "
                                  f"(inputs:shaping:ies:file {Path(asset.path).name} is not applied)")
        filters = api.GetFiltersRel()
        if filters and filters.GetTargets():
            self.warn_once("LightFilter", f"{where}: light:filters {filters.GetTargets()[0]} is not applied: "
                                          "LightFilter prims are not supported, the light is unfiltered")



def _collection_links(collection: Usd.CollectionAPI) -> Link:
    """A light's linking collection (collection:lightLink or collection:shadowLink) as
    (includes, excludes, includeRoot); None when it links everything."""
    root_attr = collection.GetIncludeRootAttr()
    include_root = bool(root_attr.Get()) if root_attr and root_attr.HasValue() else True
    includes = collection.GetIncludesRel().GetTargets() if collection.GetIncludesRel() else ()
    excludes = collection.GetExcludesRel().GetTargets() if collection.GetExcludesRel() else ()
    return collection_link(includes, excludes, include_root)


def _excluding(link: Link, path: str) -> Link:
    """``link`` with the prim at ``path`` (and so its descendants) excluded."""
    includes, excludes, include_root = link or ((), (), True)
    return collection_link(includes, (*excludes, path), include_root)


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


def _material_kind(material: UsdShade.Material, shader: UsdShade.Shader | None) -> str:
    """What a material that is not UsdPreviewSurface is, for its warning: MaterialX, MDL, Arnold
    (from its render context's surface output or its shader id), or what it lacks."""
    for output in material.GetSurfaceOutputs():
        context = output.GetBaseName().rpartition(":")[0]
        if context:
            return _RENDER_CONTEXTS.get(context, f"{context} render context")
    shader_id = shader.GetIdAttr().Get() if shader else None
    if shader_id:
        return "MaterialX" if str(shader_id).startswith("ND_") else f"shader {shader_id}"
    return "surface-less"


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
