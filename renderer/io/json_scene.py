"""JSON scene / render job -> Scene (and render settings), validated against schemas/*.schema.json.

A JSON scene maps field for field onto renderer/scene/model.py (snake_case names, the model's
defaults); light, material and camera inputs take their names, defaults and units from the input
table (renderer/scene/inputs.py) that the USD reader and writer use, so it renders exactly like
the same USD stage. Names become the prim paths that
``luces convert`` writes: ``/World/Geometry/<instance>``, ``/World/Lights/<light>``,
``/World/Cameras/<camera>``, ``/World/Materials/<material>``. Every problem is collected and
reported at once with its JSON pointer, line and column (renderer/io/json_errors.py).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

import numpy as np
from referencing import Registry, Resource

from ..errors import SceneError, UsageError
from ..frames import MAX_FRAMES, expand_pattern, parse_frames
from ..limits import FLOAT32_MAX
from ..resources import schemas_dir
from ..lighting import emission_texture, sh
from ..scene import DOME, Camera, DomeSettings, IesSettings, Instance, Light, Material, Mesh, Scene, ShadowSettings, Track, shapes
from ..scene import inputs
from ..scene.camera import look_at
from ..scene.meshprep import build_mesh, fits_float32
from ..scene.model import Link, collection_link
from ..scene.track import HELD, LINEAR
from ..usershaders import LIGHT, SHADOW_FILTER, SURFACE
from ..usershaders.binding import ShaderBinding
from ..usershaders.uniforms import merge, read_data_file, value_from_python
from .json_errors import (LucesValidator, Problem, did_you_mean, fail, pointer, read_json, schema_problems,
                          show, value_problems)

SCENE_VERSION = 1  # the newest scene format this loader reads
JOB_VERSION = 1
GEOMETRY, LIGHTS, CAMERAS, MATERIALS = "/World/Geometry", "/World/Lights", "/World/Cameras", "/World/Materials"
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
MAX_SAMPLED_FRAMES = 100_000  # frames a moving transform is sampled at

_Z_UP_TO_Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
_INPUT_NAMES = frozenset(row.scene_name for row in inputs.INPUTS)
_SHAPES: dict[str, Callable[..., Mesh]] = {"sphere": shapes.sphere, "cube": shapes.cube, "cylinder": shapes.cylinder,
                                           "cone": shapes.cone, "capsule": shapes.capsule, "plane": shapes.plane}


@lru_cache(maxsize=1)
def schemas() -> dict[str, dict]:
    """The published schemas, by kind ("scene", "job")."""
    folder = schemas_dir()
    return {kind: json.loads((folder / f"{kind}.schema.json").read_text()) for kind in ("scene", "job")}


@lru_cache(maxsize=1)
def _validators() -> dict[str, Any]:
    docs = schemas()
    registry = Registry().with_resources([(d["$id"], Resource.from_contents(d)) for d in docs.values()])
    return {kind: LucesValidator(doc, registry=registry) for kind, doc in docs.items()}


def render_defaults() -> dict[str, Any]:
    """Render settings when nothing is said: the schema's defaults (camera and frames: None)."""
    props = schemas()["scene"]["$defs"]["render"]["properties"]
    return {name: prop.get("default") for name, prop in props.items()}


def light_kinds_of(field_name: str) -> list[str]:
    """Light kinds that have a property (the schema's per-kind light branches)."""
    branches = schemas()["scene"]["$defs"]["light"]["anyOf"]
    return [b["properties"]["kind"]["const"] for b in branches if field_name in b["properties"]]


def _read(path: Path, kind: str, version: int) -> tuple[dict, str]:
    """Parse and validate one document; raises JsonError with every problem found."""
    doc, text = read_json(path, kind)
    found = doc.get("version") if isinstance(doc, dict) else None
    if type(found) is int and found > version:
        fail(path, text, [Problem("/version", f"{kind} format version {found} is newer than this Luces "
                                  f"reads (version {version})",
                                  hint=f"upgrade Luces, or write the {kind} for version {version}")])
    problems = value_problems(doc) or schema_problems(_validators()[kind], doc)
    if problems:
        fail(path, text, problems)
    return doc, text


def load_json(path: str | Path) -> tuple[Scene, dict[str, Any]]:
    """(Scene, render settings) of a JSON scene file.

    Render settings: ``resolution`` (w, h), ``camera`` (prim path or None), ``frames`` (list or
    None for start..end), ``output`` (absolute pattern), ``format``, ``aovs``, ``samples``,
    ``shadow_resolution`` (None: per light)."""
    path = Path(path)
    doc, text = _read(path, "scene", SCENE_VERSION)
    builder = _Builder(path, doc)
    scene = builder.scene()
    settings = builder.render_settings(scene, doc.get("render", {}), "/render", render_defaults(), path.parent)
    if "samples" in doc.get("render", {}):  # what a USD stage says in customLayerData luces:supersample
        scene.render_defaults["supersample"] = settings["samples"]
    if "msaa" in doc.get("render", {}):  # ... and in luces:msaa
        scene.render_defaults["msaa"] = settings["msaa"]
    if builder.problems:
        fail(path, text, builder.problems)
    return scene, settings


def is_job(path: str | Path) -> bool:
    """Whether a .json file is a render job (a top-level "scene" naming the scene file) rather than
    a scene, read as the loaders read it (a BOM, the size limit, a FIFO that must not be opened;
    the same rule as ``luces validate``). Unreadable files count as scenes, whose loader reports
    the problem."""
    try:
        doc, _ = read_json(Path(path), "scene")
    except SceneError:
        return False
    return isinstance(doc, dict) and "scene" in doc


def load_job(path: str | Path) -> tuple[Scene, dict[str, Any]]:
    """(Scene, render settings) of a render job: its scene with the job's changes applied.

    A job may name another job: the chain is followed to its scene (iteratively, so a long chain
    costs no stack) and the changes applied innermost first; a job that comes round again is a
    cycle, reported with the chain of files."""
    chain: list[tuple[Path, dict, str]] = []
    path = Path(path)
    while True:
        doc, text = _read(path, "job", JOB_VERSION)
        chain.append((path, doc, text))
        scene_file = _scene_file(path, doc, text)
        if scene_file.suffix.lower() != ".json" or not is_job(scene_file):
            break
        seen = [p.resolve() for p, _, _ in chain]
        if scene_file.resolve() in seen:
            files = " -> ".join(str(p) for p, _, _ in chain[seen.index(scene_file.resolve()):]) + f" -> {scene_file}"
            fail(path, text, [Problem("/scene", f"the jobs form a cycle: {files}",
                                      hint="a job's scene must lead to a scene file, not back to a job")])
        path = scene_file
    if scene_file.suffix.lower() == ".json":
        scene, settings = load_json(scene_file)
    else:
        from .usd import load_usd

        scene, settings = load_usd(scene_file), render_defaults()
    scene.job_files = tuple(str(p) for p, _, _ in chain)
    for path, doc, text in reversed(chain):
        builder = _Builder(path, {})
        builder.override_lights(scene, doc.get("lights", {}))
        settings = builder.render_settings(scene, doc.get("render", {}), "/render", settings, path.parent)
        if builder.problems:
            fail(path, text, builder.problems)
    return scene, settings


def _scene_file(path: Path, doc: dict, text: str) -> Path:
    """The file a job names, which must exist and be a scene (or job) file."""
    scene_file = path.parent / doc["scene"]
    problems: list[Problem] = []
    suffix = scene_file.suffix.lower()
    if not scene_file.is_file():
        problems.append(Problem("/scene", f"scene file {show(doc['scene'])} not found (looked for {scene_file})",
                                hint="paths are relative to the job file's folder"))
    elif suffix not in USD_SUFFIXES + (".json",):
        problems.append(Problem("/scene", f"{show(doc['scene'])} is not a scene file",
                                hint=f"use .json or one of {', '.join(USD_SUFFIXES)}"))
    if problems:
        fail(path, text, problems)
    return scene_file


def _single(value: Any) -> Any:
    """A number or vector at float32 precision (booleans unchanged)."""
    v = np.asarray(value)
    if v.dtype.kind == "b":
        return v
    with np.errstate(over="ignore"):  # past float32's range: inf, reported by _Builder.finite
        return v.astype(np.float32).astype(np.float64)


def compose_trs(translate: Any, rotate: Any, scale: Any) -> np.ndarray:
    """T @ Rz @ Ry @ Rx @ S: USD's xformOpOrder [translate, rotateXYZ, scale] for column vectors."""
    out = np.diag([*np.asarray(scale, dtype=np.float64), 1.0])
    for axis, degrees in enumerate(np.asarray(rotate, dtype=np.float64)):
        c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
        i, j = (axis + 1) % 3, (axis + 2) % 3
        r = np.eye(4)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        out = r @ out
    out[:3, 3] += np.asarray(translate, dtype=np.float64)
    return out


class _Builder:
    """Builds Scene parts from validated JSON, collecting semantic problems instead of stopping."""

    def __init__(self, path: Path, doc: dict) -> None:
        self.path, self.doc = path, doc
        self.problems: list[Problem] = []
        self.warnings: list[str] = []
        self.mpu = float(doc.get("meters_per_unit", 1.0))
        rot = _Z_UP_TO_Y_UP if doc.get("up_axis", "Y") == "Z" else np.eye(4)
        self.to_world = rot @ np.diag([self.mpu, self.mpu, self.mpu, 1.0])
        self.start = float(doc.get("start", Scene.start))
        self.end = float(doc.get("end", Scene.end))
        self._usd_cache: dict[Path, Scene] = {}

    def problem(self, ptr: str, reason: str, hint: str | None = None, key: bool = False) -> None:
        self.problems.append(Problem(ptr, reason, hint=hint, key=key))

    # -- values --------------------------------------------------------------------------------
    def track(self, ptr: str, spec: Any, convert: Callable[[Any], Any] = lambda v: v) -> Track:
        """Constant or keyframed value (linear, or step/hold = held)."""
        if not isinstance(spec, dict):
            return self.finite(ptr, Track.constant(convert(spec)))
        keys = spec["keyframes"]
        times = [float(k["time"]) for k in keys]
        for j in range(1, len(times)):
            if times[j] <= times[j - 1]:
                self.problem(f"{ptr}/keyframes/{j}/time", f"keyframe time {show(keys[j]['time'])} is not after "
                             f"the previous one ({show(keys[j - 1]['time'])})",
                             hint="list keyframes in increasing time, each time once")
                return Track.constant(convert(keys[0]["value"]))
        values = np.asarray([convert(k["value"]) for k in keys])
        held = spec.get("interpolation", "linear") in ("step", "hold")
        return self.finite(ptr, Track.sampled(times, values, HELD if held else LINEAR))

    def finite(self, ptr: str, track: Track) -> Track:
        """Values past float32's range turn infinite when stored at USD's precision: say so."""
        if track.values.dtype.kind == "f" and not np.all(np.isfinite(track.values)):
            self.problem(ptr, "a value is too large: inputs are 32-bit floats, at most 3.4e38 (in metres)")
            return Track.constant(np.zeros(track.values.shape[1:]))
        return track

    def length(self, value: Any) -> float:
        return float(value) * self.mpu

    def input_values(self, applies: str, ptr: str, obj: dict, group: str = "",
                     defaults_given: bool = False) -> dict[str, Any]:
        """Scene values of the input table rows of ``applies`` (a light kind, "material" or
        "camera"; the light's ``group``, "shadow" or "ies", settings) from the keys of ``obj``: names,
        defaults and units from the rows. Animated rows take constants or keyframes, rounded to
        float32, the precision USD stores them in, so that a JSON scene and its USD conversion are
        the same Scene. Absent keys take the row's default (left out when ``defaults_given``: the
        object being changed already has its values)."""
        out: dict[str, Any] = {}
        for row in inputs.rows_for(applies):
            name = row.scene_name
            if row.group != group or (name not in obj and defaults_given):
                continue
            if name not in obj:
                out[name] = Track.constant(_single(row.default)) if row.animated else row.default
            elif row.animated:
                out[name] = self.track(f"{ptr}/{name}", obj[name],
                                       lambda v, row=row: _single(inputs.convert(row, v, self.mpu)))
            else:
                value = inputs.convert(row, obj[name], self.mpu)
                if row.type == inputs.ASSET:
                    value = str(self.path.parent / value)  # files are relative to the JSON file
                out[name] = float(_single(value)) if row.type == inputs.FLOAT else value  # as USD stores a float
        return out

    def fields(self, cls: type, ptr: str, obj: dict, converters: dict[str, Callable] | None = None,
               defaults_given: bool = False) -> dict:
        """Constructor arguments of ``cls`` for the keys of ``obj`` named like its fields that are
        not table inputs (an instance's, a light's visibility, a camera's clipping range): Track
        fields take constants or keyframes, absent keys the model's defaults (left out when
        ``defaults_given``), rounded to float32 as ``input_values`` does."""
        converters = converters or {}
        out = {}
        for f in dataclasses.fields(cls):
            if f.name in _INPUT_NAMES or f.name in ("name", "path", "transform", "shadow", "ies", "shadow_link",
                                                    "light_link", "dome", "mesh", "material", "kind"):
                continue
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
            convert = converters.get(f.name)
            if f.name not in obj:
                if isinstance(default, Track) and not defaults_given:
                    out[f.name] = Track.constant(_single(default.values[0]))
            elif isinstance(default, Track):
                out[f.name] = self.track(f"{ptr}/{f.name}", obj[f.name],
                                         lambda v, c=convert or (lambda x: x): _single(c(v)))
            else:
                out[f.name] = (convert or type(default))(obj[f.name])
        return out

    def frames(self) -> np.ndarray:
        """Where animated transforms are sampled: every whole frame of the range, as the USD
        loader samples moving xforms (so both paths interpolate the same matrices)."""
        if not abs(self.end - self.start) <= MAX_FRAMES:
            if not getattr(self, "_range_reported", False):
                self._range_reported = True
                self.problem("/end", f"the frame range {self.start:g}..{self.end:g} spans more than {MAX_FRAMES} "
                             "frames", hint="give start and end of the shot")
            return np.array([self.start])
        return np.arange(math.floor(self.start), math.ceil(self.end) + 1, dtype=np.float64)

    def transform(self, ptr: str, spec: dict | None, rigid: bool) -> Track:
        """Object-to-world track. ``rigid`` (lights, cameras) converts positions to metres without
        scaling the object itself (its sizes are converted where they are given)."""
        spec = spec or {}
        parts: dict[str, Track] = {}
        if "matrix" in spec:
            parts["matrix"] = self.track(f"{ptr}/matrix", spec["matrix"])
        elif "look_at" in spec:
            la = spec["look_at"]
            parts["eye"] = self.track(f"{ptr}/look_at/eye", la["eye"])
            parts["target"] = self.track(f"{ptr}/look_at/target", la["target"])
            up = np.asarray(la.get("up", (0.0, 1.0, 0.0)), dtype=np.float64)
        else:
            for name in ("translate", "rotate", "scale"):
                if name in spec:
                    parts[name] = self.track(f"{ptr}/{name}", spec[name])
        unscale = np.diag([1.0 / self.mpu] * 3 + [1.0]) if rigid else np.eye(4)

        def at(t: float) -> np.ndarray:
            v = {name: track.at(t) for name, track in parts.items()}
            if "matrix" in v:
                local = np.asarray(v["matrix"], dtype=np.float64)
            elif "eye" in v:
                if np.linalg.norm(np.subtract(v["eye"], v["target"])) < 1e-12:
                    raise ValueError("look_at: eye and target are the same point")
                local = look_at(v["eye"], v["target"], up)
            else:
                local = compose_trs(v.get("translate", (0, 0, 0)), v.get("rotate", (0, 0, 0)), v.get("scale", (1, 1, 1)))
            return self.to_world @ local @ unscale

        animated = any(track.is_animated for track in parts.values())
        count = math.ceil(self.end) - math.floor(self.start) + 1
        if animated and count > MAX_SAMPLED_FRAMES:
            self.problem(ptr, f"moving transforms are sampled at every frame from start to end: {count} "
                         f"frames is over the limit of {MAX_SAMPLED_FRAMES}", hint="shorten the frame range")
            return Track.constant(np.eye(4))
        times = self.frames() if animated else np.array([self.start])
        try:
            with np.errstate(all="ignore"):
                mats = np.stack([at(t) for t in times])
        except ValueError as exc:
            self.problem(ptr, str(exc), hint="put the eye somewhere else than the target")
            return Track.constant(np.eye(4))
        if not np.all(np.abs(mats) <= FLOAT32_MAX):  # NaN fails too; the GPU gets 32-bit floats
            self.problem(ptr, "the transform is past 32-bit float range, 3.4e38 (its numbers are too large)")
            return Track.constant(np.eye(4))
        if "matrix" in parts and not np.allclose(mats[:, 3], [0, 0, 0, 1]):
            self.problem(f"{ptr}/matrix", "the last row of a transform matrix must be [0, 0, 0, 1]",
                         hint="matrices are for column vectors: put the translation in the last column")
        return Track.sampled(times, mats) if len(times) > 1 else Track.constant(mats[0])

    def invertible(self, ptr: str, track: Track, what: str) -> None:
        with np.errstate(all="ignore"):
            dets = [np.linalg.det(m[:3, :3]) for m in track.values]
        if min(abs(d) for d in dets) < 1e-12:
            self.problem(ptr, f"the {what} transform is singular (zero scale)", hint=f"{what}s need a non-zero scale")

    def unique(self, items: list[dict], group: str, what: str) -> None:
        seen: dict[str, int] = {}
        for i, item in enumerate(items):
            name = item["name"]
            if name in seen:
                self.problem(f"/{group}/{i}/name", f"duplicate {what} name {show(name)} ({group}/{seen[name]} "
                             "has it too)", hint=f"give every {what} its own name")
            seen.setdefault(name, i)

    def lookup(self, ptr: str, name: str, index: dict[str, int], what: str) -> int:
        if name in index:
            return index[name]
        self.problem(ptr, f"no {what} named {show(name)}" + did_you_mean(name, index),
                     hint=f"{what}s in this file: {', '.join(index) or 'none'}")
        return 0

    # -- the scene -----------------------------------------------------------------------------
    def scene(self) -> Scene:
        doc = self.doc
        for group, what in (("materials", "material"), ("meshes", "mesh"), ("instances", "instance"),
                            ("lights", "light"), ("cameras", "camera")):
            self.unique(doc.get(group, []), group, what)
        if self.end < self.start:
            self.problem("/end" if "end" in doc else "/start", f"end {self.end:g} is before start {self.start:g}",
                         hint="end defaults to 1" if "end" not in doc else None)
        scene = Scene(source=str(self.path), start=self.start, end=self.end, up_axis=doc.get("up_axis", "Y"))
        scene.fps = float(doc.get("fps", scene.fps))
        scene.specular_model = doc.get("specular_model", scene.specular_model)
        if "ambient" in doc:
            scene.ambient = self.track("/ambient", doc["ambient"])
        scene.materials = [Material(name=f"{MATERIALS}/{m['name']}", **self.input_values("material", f"/materials/{i}", m),
                                    shaders=self.shader_bindings(f"/materials/{i}", m, (SURFACE,)))
                           for i, m in enumerate(doc.get("materials", []))]
        materials = {m["name"]: i for i, m in enumerate(doc.get("materials", []))}
        meshes = {m["name"]: i for i, m in enumerate(doc["meshes"])}
        scene.meshes = [self.mesh(f"/meshes/{i}", m) for i, m in enumerate(doc["meshes"])]
        for i, obj in enumerate(doc["instances"]):
            ptr = f"/instances/{i}"
            if "material" in obj:
                material = self.lookup(f"{ptr}/material", obj["material"], materials, "material")
            else:
                if "default" not in materials:
                    materials["default"] = len(scene.materials)
                    scene.materials.append(Material(name=f"{MATERIALS}/default",
                                                    **self.input_values("material", "/materials", {})))
                material = materials["default"]
            scene.instances.append(Instance(
                path=f"{GEOMETRY}/{obj['name']}", mesh=self.lookup(f"{ptr}/mesh", obj["mesh"], meshes, "mesh"),
                material=material, transform=self.transform(f"{ptr}/transform", obj.get("transform"), False),
                **self.fields(Instance, ptr, obj)))
        for i, obj in enumerate(doc.get("lights", [])):
            scene.lights.append(self.light(f"/lights/{i}", obj))
        for i, obj in enumerate(doc["cameras"]):
            ptr = f"/cameras/{i}"
            camera = Camera(path=f"{CAMERAS}/{obj['name']}",
                            transform=self.transform(f"{ptr}/transform", obj.get("transform"), True),
                            **self.fields(Camera, ptr, obj, {"near": self.length, "far": self.length}),
                            **self.input_values("camera", ptr, obj))
            camera.near, camera.far = float(_single(camera.near)), float(_single(camera.far))
            self.invertible(f"{ptr}/transform", camera.transform, "camera")
            if not math.isfinite(camera.far):
                self.problem(f"{ptr}/far", "far is too large: clipping distances are 32-bit floats, at most 3.4e38")
            elif camera.far <= camera.near:
                self.problem(f"{ptr}/far", f"far ({show(obj.get('far', Camera.far))}) must be beyond near "
                             f"({show(obj.get('near', Camera.near))})")
            scene.cameras.append(camera)
        scene.warnings = self.warnings
        return scene

    def light(self, ptr: str, obj: dict) -> Light:
        kind = obj["kind"]
        light = Light(path=f"{LIGHTS}/{obj['name']}", kind=kind,
                      transform=self.transform(f"{ptr}/transform", obj.get("transform"), True),
                      **self.fields(Light, ptr, obj), **self.input_values(kind, ptr, obj))
        self.invertible(f"{ptr}/transform", light.transform, "light")
        if "shadow" in obj:
            light.shadow = self.shadow(kind, f"{ptr}/shadow", obj["shadow"])
        if "ies" in obj:
            light.ies = self.ies(kind, f"{ptr}/ies", obj["ies"])
        reason = emission_texture.problem(light.texture) if light.texture else None
        if reason is not None:
            self.warnings.append(f"{ptr}/texture: {Path(light.texture).name} {reason}: the rect emits its plain "
                                 "colour")
            light.texture = ""
        for name in ("shadow_link", "light_link"):
            if name in obj:
                setattr(light, name, self.link(f"{ptr}/{name}", obj[name]))
        if light.kind == DOME:
            light.dome = self.dome(f"{ptr}/dome", obj.get("dome", {}))
        light.shaders = self.shader_bindings(ptr, obj, (LIGHT, SHADOW_FILTER))
        return light

    def shader_bindings(self, ptr: str, obj: dict, kinds: tuple[str, ...]) -> dict[str, ShaderBinding]:
        """``shaders`` (hook -> file), with the values of ``shaderData`` (a data file) and then
        ``uniforms`` (constants or keyframes; strings name textures), which win (docs/shaders.md)."""
        shaders = {kind: asset for kind, asset in obj.get("shaders", {}).items() if kind in kinds}
        if not shaders:
            return {}
        folder = self.path.parent
        data = read_data_file(folder / obj["shaderData"], self.start, f"{self.path}:{ptr}/shaderData") \
            if "shaderData" in obj else []
        values = []
        for name, spec in obj.get("uniforms", {}).items():
            where = f"{self.path}:{ptr}/uniforms/{name}"
            if isinstance(spec, dict):
                keys = spec["keyframes"]
                held = spec.get("interpolation", "linear") in ("step", "hold")
                values.append(value_from_python(name, [k["value"] for k in keys], where, folder,
                                                times=[float(k["time"]) for k in keys],
                                                interpolation=HELD if held else LINEAR))
            else:
                values.append(value_from_python(name, spec, where, folder))
        merged = merge(data, values)
        return {kind: ShaderBinding(kind, asset, f"{self.path}:{ptr}/shaders/{kind}", folder, merged)
                for kind, asset in shaders.items()}

    def link(self, ptr: str, obj: dict) -> Link:
        """A ``shadow_link`` or ``light_link``: (includes, excludes, include_root) as prim paths;
        None links every instance (as USD)."""
        names = {i["name"] for i in self.doc["instances"]}
        paths: dict[str, tuple[str, ...]] = {}
        for group in ("includes", "excludes"):
            for j, item in enumerate(obj.get(group, [])):
                if not item.startswith("/") and item not in names:
                    self.problem(f"{ptr}/{group}/{j}", f"no instance named {show(item)}" + did_you_mean(item, names),
                                 hint="name an instance, or give a prim path such as /World/Geometry")
            paths[group] = tuple(item if item.startswith("/") else f"{GEOMETRY}/{item}" for item in obj.get(group, []))
        return collection_link(paths["includes"], paths["excludes"], bool(obj.get("include_root", True)))

    def dome(self, ptr: str, obj: dict) -> DomeSettings:
        dome = DomeSettings(stage_up=self.doc.get("up_axis", "Y"),
                            **{k: obj[k] for k in ("texture_format", "pole_axis", "order", "extract_sun", "shadowed",
                                                      "per_vertex")
                               if k in obj})
        if "texture" in obj:
            texture = self.path.parent / obj["texture"]
            if not texture.is_file():
                self.problem(f"{ptr}/texture", f"texture {show(obj['texture'])} not found (looked for {texture})",
                             hint="paths are relative to the JSON file's folder")
            dome.texture = str(texture)
        if "coefficients" in obj and "preset" in obj:
            self.problem(f"{ptr}/preset", "give coefficients or a preset, not both", key=True)
        try:
            if "coefficients" in obj:
                dome.coefficients = sh.coefficients_from_list(obj["coefficients"])
            elif "preset" in obj:
                dome.coefficients = sh.preset(obj["preset"])
            if dome.coefficients is not None:
                dome.order = sh.order_of(dome.coefficients)
        except SceneError as exc:
            self.problem(f"{ptr}/coefficients" if "coefficients" in obj else f"{ptr}/preset", exc.message, hint=exc.hint)
            dome.coefficients = None
        return dome

    def ies(self, kind: str, ptr: str, obj: dict) -> IesSettings | None:
        """A light's ``ies`` object: the profile file (relative to the JSON file's folder), parsed
        (renderer/lighting/ies.py), with its angle scale and normalize switch."""
        from ..lighting import ies

        values = self.input_values(kind, ptr, obj, group="ies")
        try:
            return IesSettings(**values, profile=ies.load(values["file"]))
        except SceneError as exc:
            self.problem(f"{ptr}/file", f"{exc.message} ({':'.join(p for p in (exc.file, exc.where) if p)})",
                         hint=exc.hint)
            return None

    def shadow(self, kind: str, ptr: str, obj: dict, base: ShadowSettings | None = None) -> ShadowSettings:
        values = self.input_values(kind, ptr, obj, group="shadow", defaults_given=base is not None)
        return dataclasses.replace(base or ShadowSettings(), **values)

    def mesh(self, ptr: str, obj: dict) -> Mesh:
        name = obj["name"]
        if "shape" in obj:
            params = {k: v for k, v in obj.items() if k not in ("name", "shape")}
            mesh = _SHAPES[obj["shape"]](**params, name=name)
            if not fits_float32(mesh.points):
                self.problem(ptr, f"the {obj['shape']} is too large: points are 32-bit floats, at most 3.4e38",
                             hint="make it smaller (or give the scene a larger metersPerUnit)")
                return shapes.cube(name=name)
            return mesh
        if "file" in obj:
            return self.file_mesh(ptr, obj)
        points = _single(obj["points"])
        if not np.all(np.isfinite(points)):
            row = int(np.argwhere(~np.all(np.isfinite(points), axis=-1))[0][0])
            self.problem(f"{ptr}/points/{row}", "a coordinate is too large: points are 32-bit floats, at most 3.4e38",
                         hint="scale the mesh down (or give the scene a larger metersPerUnit)")
            return shapes.cube(name=name)
        # Checked on the Python ints: an index past the points may not even fit in an int64.
        too_big = next((j for j, tri in enumerate(obj["triangles"]) if max(tri) >= len(points)), None)
        if too_big is not None:
            self.problem(f"{ptr}/triangles/{too_big}", f"vertex index {max(obj['triangles'][too_big])} is out of "
                         f"range: the mesh has {len(points)} points", hint=f"indices count from 0 to {len(points) - 1}")
            return shapes.cube(name=name)
        triangles = np.asarray(obj["triangles"], dtype=np.int64)
        normals = None
        if "normals" in obj:
            normals = np.asarray(obj["normals"], dtype=np.float64)
            if len(normals) != len(points):
                self.problem(f"{ptr}/normals", f"has {len(normals)} normals for {len(points)} points",
                             hint="give one normal per point, or leave normals out")
                normals = None
        mesh, notes = build_mesh(name, points, np.full(len(triangles), 3), triangles.ravel(), normals=normals)
        self.warnings.extend(f"{self.path}: meshes/{ptr.rsplit('/', 1)[1]}: {note}" for note in notes)
        if len(mesh.triangles) == 0:
            self.problem(f"{ptr}/triangles", "every triangle has zero area", hint="check the points")
            return shapes.cube(name=name)
        return mesh

    def file_mesh(self, ptr: str, obj: dict) -> Mesh:
        """The geometry of a USD file (or of one prim in it) merged into one mesh in that file's
        world space, so the JSON instance places it as a whole."""
        file = self.path.parent / obj["file"]
        placeholder = shapes.cube(name=obj["name"])
        if not file.is_file():
            self.problem(f"{ptr}/file", f"mesh file {show(obj['file'])} not found (looked for {file})",
                         hint="paths are relative to the JSON file's folder")
            return placeholder
        if file.suffix.lower() not in USD_SUFFIXES:
            self.problem(f"{ptr}/file", f"{show(obj['file'])} is not a USD file",
                         hint=f"use one of {', '.join(USD_SUFFIXES)}")
            return placeholder
        if file not in self._usd_cache:
            from .usd import load_usd

            try:
                self._usd_cache[file] = load_usd(file)
            except SceneError as exc:
                self.problem(f"{ptr}/file", f"cannot use {show(obj['file'])}: {exc}")
                return placeholder
            self.warnings.extend(f"{file}: {w}" for w in self._usd_cache[file].warnings)
        sub = self._usd_cache[file]
        prim = obj.get("prim")
        chosen = [inst for inst in sub.instances if prim is None or inst.path == prim or inst.path.startswith(prim + "/")]
        if not chosen:
            self.problem(f"{ptr}/prim", f"no geometry at {prim} in {obj['file']}"
                         + did_you_mean(prim, [inst.path for inst in sub.instances]))
            return placeholder
        points, normals, triangles, count = [], [], [], 0
        to_file_units = np.linalg.inv(self.to_world)  # the JSON instance's transform brings it back
        for inst in chosen:
            mesh, m = sub.meshes[inst.mesh], to_file_units @ np.asarray(inst.transform.at(sub.start))
            points.append(mesh.points @ m[:3, :3].T + m[:3, 3])
            n = mesh.normals @ np.linalg.inv(m[:3, :3])
            normals.append(n / np.linalg.norm(n, axis=1, keepdims=True))
            tris = mesh.triangles if np.linalg.det(m[:3, :3]) > 0 else mesh.triangles[:, ::-1]
            triangles.append(tris + count)
            count += len(mesh.points)
        return Mesh(name=obj["name"], points=np.concatenate(points), normals=np.concatenate(normals),
                    triangles=np.concatenate(triangles).astype(np.int32))

    # -- render settings and job overrides -------------------------------------------------------
    def render_settings(self, scene: Scene, spec: dict, ptr: str, base: dict, folder: Path) -> dict[str, Any]:
        """``base`` with the keys of ``spec`` replaced, checked against the scene."""
        out = dict(base)
        out.update({k: v for k, v in spec.items()})
        out["resolution"] = tuple(out["resolution"])
        if "output" in spec or not Path(out["output"]).is_absolute():
            out["output"] = os.path.normpath(os.path.abspath(folder / out["output"]))
        try:
            expand_pattern(out["output"], 1)
        except UsageError as exc:
            self.problem(f"{ptr}/output", exc.message, hint=exc.hint)
        if "shader_paths" in spec:
            out["shader_paths"] = [os.path.normpath(folder / p) for p in spec["shader_paths"]]
        if "shaders" in spec:
            out["shaders"] = {**(base.get("shaders") or {}),
                              **{name: os.path.normpath(folder / p) for name, p in spec["shaders"].items()}}
        if "frames" in spec:
            try:
                out["frames"] = parse_frames(spec["frames"])
            except UsageError as exc:
                self.problem(f"{ptr}/frames", exc.message, hint=exc.hint)
        if "camera" in spec:
            out["camera"] = self.find(f"{ptr}/camera", spec["camera"], [c.path for c in scene.cameras], "camera")
            if out["camera"] is not None:
                chosen = scene.camera(out["camera"])
                scene.cameras.remove(chosen)
                scene.cameras.insert(0, chosen)
        names = {p.rsplit("/", 1)[1] for p in (light.path for light in scene.lights)}
        for j, aov in enumerate(spec.get("aovs", [])):
            if aov.startswith("shadow.") and aov[7:] not in names:
                self.problem(f"{ptr}/aovs/{j}", f"no light named {show(aov[7:])}" + did_you_mean(aov[7:], names))
        return out

    def find(self, ptr: str, key: str, paths: list[str], what: str, as_key: bool = False) -> str | None:
        """The one path named by ``key``: a full prim path, or the last part of one."""
        matches = [p for p in paths if p == key] if key.startswith("/") else \
            [p for p in paths if p.rsplit("/", 1)[1] == key]
        if len(matches) == 1:
            return matches[0]
        if matches:
            self.problem(ptr, f"{show(key)} names {len(matches)} {what}s: {', '.join(matches)}",
                         hint="use the prim path", key=as_key)
        else:
            names = paths + [p.rsplit("/", 1)[1] for p in paths]
            self.problem(ptr, f"no {what} {show(key)}" + did_you_mean(key, names),
                         hint=f"{what}s in the scene: {', '.join(paths) or 'none'}", key=as_key)
        return None

    def override_lights(self, scene: Scene, overrides: dict[str, dict]) -> None:
        """Apply a job's light changes; ``enable: false`` removes the light."""
        by_path = {light.path: light for light in scene.lights}
        for key, change in overrides.items():
            ptr = pointer(["lights", key])
            path = self.find(ptr, key, list(by_path), "light", as_key=True)
            if path is None:
                continue
            light = by_path[path]
            for name in change:
                if name not in ("enable", "shadow") and light.kind not in light_kinds_of(name):
                    self.problem(f"{ptr}/{name}", f"{name} does not apply to {light.kind} lights", key=True,
                                 hint=f"it applies to {', '.join(k + ' lights' for k in light_kinds_of(name))}")
                if name == "shadow" and light.kind not in light_kinds_of("shadow"):
                    self.problem(f"{ptr}/shadow", f"{light.kind} lights cast no shadows", key=True)
            changed = {**self.fields(Light, ptr, change, defaults_given=True),
                       **self.input_values(light.kind, ptr, change, defaults_given=True)}
            for name, value in changed.items():
                setattr(light, name, value)
            if "shadow" in change:
                light.shadow = self.shadow(light.kind, f"{ptr}/shadow", change["shadow"], light.shadow)
            if change.get("enable", True) is False:
                scene.lights.remove(light)
