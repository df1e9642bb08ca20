"""Uniform values for user shaders: what a scene gives, checked against what the file declares.

A value comes from an attribute (``luces:shader:uniform:NAME`` in USD, ``uniforms`` in JSON, time
sampled), from a data file attached whole (``luces:shader:data``, a JSON object of name -> value or
name -> list of per-frame values) or from a script (``registry.set_uniform``). The rule when two
give one name: a script's value wins over the attribute, and the attribute over the data file,
as a stronger USD opinion wins over a weaker one.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SceneError, ShaderError
from ..scene.track import HELD, Track
from .source import ShaderSource, UniformDecl, is_file

log = logging.getLogger("luces")

FLOAT, INT, BOOL, TEXTURE = "float", "int", "bool", "texture"
# GLSL uniform type -> (value category, components per element)
GLSL_TYPES: dict[str, tuple[str, int]] = {
    "float": (FLOAT, 1), "vec2": (FLOAT, 2), "vec3": (FLOAT, 3), "vec4": (FLOAT, 4),
    "mat3": (FLOAT, 9), "mat4": (FLOAT, 16),
    "int": (INT, 1), "ivec2": (INT, 2), "ivec3": (INT, 3), "ivec4": (INT, 4),
    "bool": (BOOL, 1), "sampler2D": (TEXTURE, 1),
}
DATA_FILE = "data file"


@dataclass(frozen=True)
class UniformValue:
    """One uniform's value as the scene gives it: a track of numbers (one row of ``components``
    per time) or a texture path; ``where`` names the attribute, JSON pointer or file."""

    name: str
    category: str
    components: int
    where: str
    track: Track | None = None
    texture: Path | None = None
    source: str = "attribute"  # or DATA_FILE, or "script"

    def at(self, t: float) -> np.ndarray:
        return np.atleast_1d(np.asarray(self.track.at(t), dtype=np.float64)).reshape(-1)


def value_from_python(name: str, value: Any, where: str, base: Path | None, source: str = "attribute",
                      times: Any = None, interpolation: str = HELD) -> UniformValue:
    """A JSON or Python value (or, with ``times``, one value per time, interpolated so): numbers,
    bools, lists of them, or a string naming a texture (relative to ``base``)."""
    if isinstance(value, (str, Path)):
        path = Path(value)
        return UniformValue(name, TEXTURE, 1, where, texture=path if path.is_absolute() or base is None else base / path,
                            source=source)
    samples = [value] if times is None else list(value)
    try:
        arrays = [np.asarray(v) for v in samples]
    except ValueError:  # ragged lists
        arrays = []
    kinds = {a.dtype.kind for a in arrays}
    if not arrays or kinds - set("biuf") or len({a.size for a in arrays}) != 1:
        raise SceneError(f"uniform {name!r} has a value that is not numbers of one size: {value!r}", where=where,
                         hint="a number, a bool, or a list of numbers (one per component)")
    if kinds == {"b"}:
        category = BOOL
    elif kinds <= {"i", "u"}:
        category = INT
    else:
        category = FLOAT
    flat = np.stack([a.reshape(-1).astype(np.float64) for a in arrays])
    if not np.all(np.isfinite(flat)):
        raise SceneError(f"uniform {name!r} holds NaN or inf", where=where, hint="give finite numbers")
    if times is None:
        track = Track(np.zeros(1), flat[:1])
    else:
        try:
            track = Track.sampled(times, flat, interpolation)
        except ValueError as exc:
            raise SceneError(f"uniform {name!r}: {exc}", where=where, hint="one value per time, times increasing") \
                from exc
    return UniformValue(name, category, flat.shape[1], where, track=track, source=source)


def read_data_file(path: Path, start: float, where: str) -> list[UniformValue]:
    """A JSON data file of name -> value, or name -> {"frames": [one value per frame]} starting at
    time code ``start``; texture paths in it are relative to the file."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:  # before ValueError: they are ValueErrors
        raise SceneError(f"shader data file {path} is not JSON: {exc}", where=where,
                         hint="a JSON object of uniform name -> value") from exc
    except (OSError, ValueError) as exc:  # ValueError: a name the OS cannot hold (a NUL byte)
        raise SceneError(f"cannot read shader data file {path}: {getattr(exc, 'strerror', None) or exc}",
                         where=where, hint="check the file exists") from exc
    if not isinstance(data, dict):
        raise SceneError(f"shader data file {path} holds {type(data).__name__}, not an object", where=where,
                         hint='a JSON object such as {"u_bands": 3, "u_tint": [1, 0.5, 0]}')
    out = []
    for name, value in data.items():
        pointer = f"{path}#/{name}"
        if isinstance(value, dict):
            frames = value.get("frames")
            if set(value) != {"frames"} or not isinstance(frames, list) or not frames:
                raise SceneError(f"data for uniform {name!r} is an object but not {{\"frames\": [...]}}",
                                 where=pointer, hint="per-frame values go in a non-empty \"frames\" list")
            out.append(value_from_python(name, frames, pointer, path.parent, DATA_FILE,
                                         times=start + np.arange(len(frames), dtype=np.float64)))
        else:
            out.append(value_from_python(name, value, pointer, path.parent, DATA_FILE))
    return out


def merge(*layers: list[UniformValue]) -> dict[str, UniformValue]:
    """Values by name, a later layer's winning (weakest first: data file, attributes, script)."""
    out: dict[str, UniformValue] = {}
    for layer in layers:
        out.update({v.name: v for v in layer})
    return out


def check_uniforms(source: ShaderSource, values: dict[str, UniformValue], where: str) -> dict[str, UniformValue]:
    """The values for every uniform ``source`` declares, each checked for type and size; an error
    names the file, the uniform and ``where`` (the binding prim or JSON pointer). Values it does
    not declare are dropped (``warn_unused`` tells of those no shader of the prim declares)."""
    out = {}
    for name, decl in source.uniforms.items():
        value = values.get(name)
        if value is None:
            raise ShaderError(f"uniform {decl.glsl_type} {name} has no value at {where}", file=str(source.path),
                              line=decl.line, hint=f"author luces:shader:uniform:{name} on {where}, or give it "
                                                   "in the shader's data file")
        _check_type(source, decl, value)
        out[name] = value
    return out


def warn_unused(values: dict[str, UniformValue], sources: list[ShaderSource]) -> None:
    """One warning per value that no shader bound to the prim declares (a typo, or a stale entry)."""
    declared = {name for source in sources for name in source.uniforms}
    files = ", ".join(str(source.path) for source in sources)
    for name in sorted(set(values) - declared):
        log.warning("%s: %s %r is not a uniform of %s; it is ignored", values[name].where,
                    "data-file entry" if values[name].source == DATA_FILE else "value", name, files)


def _check_type(source: ShaderSource, decl: UniformDecl, value: UniformValue) -> None:
    if decl.glsl_type not in GLSL_TYPES:
        raise ShaderError(f"uniform {decl.glsl_type} {decl.name}: Luces cannot feed a {decl.glsl_type}",
                          file=str(source.path), line=decl.line, hint=f"use one of {', '.join(GLSL_TYPES)}")
    category, components = GLSL_TYPES[decl.glsl_type]
    expected = components * (decl.count or 1)
    declared = f"{decl.glsl_type} {decl.name}" + (f"[{decl.count}]" if decl.count else "")
    fits = value.category == category or (category == FLOAT and value.category == INT)
    if category == TEXTURE:
        fits = value.category == TEXTURE
    if not fits:
        raise ShaderError(f"uniform {declared} gets a {value.category} value from {value.where}",
                          file=str(source.path), line=decl.line, hint=f"give it a {category} value")
    if category == TEXTURE and not is_file(value.texture):
        raise ShaderError(f"texture for uniform {declared} not found: {value.texture}", file=str(source.path),
                          line=decl.line, hint=f"check the image path given at {value.where}")
    if category != TEXTURE and value.components != expected:
        raise ShaderError(f"uniform {declared} needs {expected} numbers; {value.where} gives {value.components}",
                          file=str(source.path), line=decl.line,
                          hint="match the declaration's type and array length")
