"""User shader bindings in USD: ``luces:shader:*`` on Materials and lights (docs/shaders.md).

    uniform asset luces:shader:surface = @toon.glsl@          (on a Material)
    uniform asset luces:shader:light = @gobo.glsl@            (on a light)
    uniform asset luces:shader:shadowFilter = @poisson.glsl@  (on a light)
    float luces:shader:uniform:u_bands.timeSamples = {...}    (any of the types below)
    asset luces:shader:data = @params.json@                   (name -> value, or {"frames": [...]})

Assets resolve as USD resolves them, against the layer that authored them; a file inside a usdz
package is copied out once per load, so includes beside it resolve too.
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
import zipfile
from pathlib import Path
import numpy as np
from pxr import Sdf, Usd

from ..errors import SceneError
from ..scene.track import Track
from ..usershaders.binding import ShaderBinding
from ..usershaders.uniforms import (BOOL, FLOAT, INT, TEXTURE, UniformValue, merge, read_data_file)

PREFIX = "luces:shader:"
UNIFORM_PREFIX = PREFIX + "uniform:"
DATA = PREFIX + "data"
# USD value type -> (uniform category, components)
USD_UNIFORM_TYPES: dict[str, tuple[str, int]] = {
    **{name: (FLOAT, 1) for name in ("float", "double", "half")},
    **{f"{base}{n}": (FLOAT, n) for base in ("float", "double", "half") for n in (2, 3, 4)},
    **{name: (FLOAT, 3) for name in ("color3f", "color3d", "vector3f", "vector3d", "point3f", "normal3f")},
    **{name: (FLOAT, 4) for name in ("color4f", "color4d")},
    "matrix3d": (FLOAT, 9), "matrix4d": (FLOAT, 16),
    "int": (INT, 1), "int2": (INT, 2), "int3": (INT, 3), "int4": (INT, 4), "bool": (BOOL, 1),
    "asset": (TEXTURE, 1),
}


def read_bindings(prim: Usd.Prim, kinds: tuple[str, ...], start: float, file: str) -> dict[str, ShaderBinding]:
    """The user shaders ``prim`` binds (of ``kinds``), each with the prim's uniform values: the
    data file's, then the attributes', which win (docs/shaders.md)."""
    attrs = {kind: prim.GetAttribute(PREFIX + kind) for kind in kinds}
    authored = {kind: a for kind, a in attrs.items() if a and a.HasAuthoredValue()}
    if not authored:
        return {}
    where = str(prim.GetPath())
    data: list[UniformValue] = []
    data_attr = prim.GetAttribute(DATA)
    if data_attr and data_attr.HasAuthoredValue():
        data_file, anchor = asset_file(data_attr, file)
        data = read_data_file(anchor / data_file, start, f"{where}.{DATA}")
    values = merge(data, [_uniform(a, file) for a in prim.GetAttributes() if a.GetName().startswith(UNIFORM_PREFIX)])
    out = {}
    for kind, attr in authored.items():
        asset, anchor = asset_file(attr, file)
        out[kind] = ShaderBinding(kind, str(asset), f"{where}.{PREFIX}{kind}", anchor, values)
    return out


def asset_file(attr: Usd.Attribute, file: str) -> tuple[Path, Path]:
    """The file an asset attribute names, and the folder of the layer that authored it: resolved
    as USD does (usdz members copied out), or as written where USD found nothing (the shader
    search paths may still hold it)."""
    value = attr.Get()
    where = f"{attr.GetPrim().GetPath()}.{attr.GetName()}"
    if not isinstance(value, Sdf.AssetPath) or not value.path:
        raise SceneError(f"{attr.GetName()} is not an asset path", file=file, where=where,
                         hint=f"author it as asset {attr.GetName()} = @file@")
    resolved = value.resolvedPath
    if "[" in resolved and resolved.endswith("]"):
        member = _from_package(resolved)
        return member, member.parent
    layer = attr.GetPropertyStack(Usd.TimeCode.Default())[0].layer
    anchor = Path(layer.realPath).parent if layer.realPath else Path(file).parent
    return (Path(resolved) if resolved else Path(value.path)), anchor


def _uniform(attr: Usd.Attribute, file: str) -> UniformValue:
    name = attr.GetName()[len(UNIFORM_PREFIX):]
    where = f"{attr.GetPrim().GetPath()}.{attr.GetName()}"
    type_name = str(attr.GetTypeName().scalarType)
    if type_name not in USD_UNIFORM_TYPES:
        raise SceneError(f"uniform {name!r} has USD type {attr.GetTypeName()}, which no GLSL uniform takes",
                         file=file, where=where, hint=f"use one of {', '.join(sorted(USD_UNIFORM_TYPES))}")
    category = USD_UNIFORM_TYPES[type_name][0]
    if category == TEXTURE:
        texture, anchor = asset_file(attr, file)
        return UniformValue(name, TEXTURE, 1, where, texture=anchor / texture)
    times = attr.GetTimeSamples()
    samples = [attr.Get(t) for t in times] if times else [attr.Get()]
    # np.asarray of a Gf matrix gives its rows: Gf is row-vector, so those are the columns of the
    # column-vector matrix, which is the order a GLSL mat is written in.
    rows = [None if v is None else np.asarray(v, dtype=np.float64).reshape(-1) for v in samples]
    if any(r is None for r in rows) or len({len(r) for r in rows}) != 1:
        raise SceneError(f"uniform {name!r} has no value, or values of different lengths", file=file, where=where,
                         hint="author a value (or time samples) of one length")
    flat = np.stack(rows)
    if not np.all(np.isfinite(flat)):
        raise SceneError(f"uniform {name!r} holds NaN or inf", file=file, where=where, hint="author finite values")
    track = Track.sampled(times, flat) if times else Track(np.zeros(1), flat)
    return UniformValue(name, category, flat.shape[1], where, track=track)


_EXTRACTED: dict[str, Path] = {}


def _from_package(resolved: str) -> Path:
    """A file inside a usdz package, copied (with the package's other members, so its includes
    resolve) into a folder that lives until the process exits."""
    package = resolved[: resolved.index("[")]
    folder = _EXTRACTED.get(package)
    if folder is None:
        folder = Path(tempfile.mkdtemp(prefix="luces-usdz-"))
        atexit.register(shutil.rmtree, folder, True)
        with zipfile.ZipFile(package) as archive:  # a usdz is a plain (uncompressed) zip archive
            for member in archive.namelist():
                target = (folder / member).resolve()
                if target.is_relative_to(folder.resolve()):  # no member may land outside the folder
                    target.parent.mkdir(parents=True, exist_ok=True)
                    target.write_bytes(archive.read(member))
        _EXTRACTED[package] = folder
    return folder / resolved[resolved.index("[") + 1: -1]
