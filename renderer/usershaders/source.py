"""A user shader file: read once, checked against its hook's contract, its uniforms parsed.

Paths resolve as USD assets do, relative to the layer (or JSON file) that named them, then in each
``--shader-path`` folder and in the built-in shaders/; a file outside all of those is refused, so a
scene cannot pull GLSL from anywhere on the machine.
"""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from ..errors import ShaderError
from ..resources import shaders_dir
from .contract import HOOKS

SHADER_SUFFIXES = (".glsl", ".frag", ".vert")
_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.DOTALL)
_UNIFORM = re.compile(r"^[ \t]*uniform\s+(\w+)\s+(\w+)\s*(?:\[\s*(\d+)\s*\])?\s*;", re.MULTILINE)
_FUNCTION = re.compile(r"^[ \t]*(\w+)\s+(\w+)\s*\(([^;{)]*)\)\s*\{", re.MULTILINE)
_CONST = re.compile(r"^[ \t]*const\s+\w+\s+(\w+)\s*(?:\[[^\]]*\])?\s*=", re.MULTILINE)
_QUALIFIERS = ("in", "out", "inout", "const", "highp", "mediump", "lowp")


@dataclass(frozen=True)
class UniformDecl:
    """A ``uniform`` the user's file declares: GLSL type, array length (None: not an array), line."""

    name: str
    glsl_type: str
    count: int | None
    line: int


@dataclass(frozen=True)
class ShaderSource:
    """One user shader file for one hook, read and checked."""

    kind: str
    path: Path
    text: str
    uniforms: dict[str, UniformDecl] = field(default_factory=dict)
    top_level: tuple[str, ...] = ()  # functions and consts a per-light copy renames

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()[:16]


def is_file(path: Path) -> bool:
    """Whether ``path`` names a readable file; a name the OS cannot hold (a NUL byte) names none."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def resolve_shader_path(asset: str, anchor: Path | None, search_paths: tuple[Path, ...], where: str) -> Path:
    """The file a scene's shader reference names: relative to ``anchor`` (the authoring layer's
    folder), else in a search path, else in the built-in shaders/. Refused outside all of them."""
    if not asset or not asset.strip():
        raise ShaderError("empty shader path", file=where, hint="name a .glsl file")
    given = Path(asset)
    roots = tuple(r.resolve() for r in ((anchor,) if anchor else ()) + tuple(search_paths) + (shaders_dir(),))
    candidates = [given] if given.is_absolute() else [root / given for root in roots]
    found = next((c.resolve() for c in candidates if is_file(c)), None)
    if found is None:
        looked = ", ".join(str(r) for r in roots)
        raise ShaderError(f"shader file {asset!r} not found", file=where, hint=f"looked in {looked}; "
                          "add its folder with --shader-path DIR")
    if not any(found.is_relative_to(root) for root in roots):
        raise ShaderError(f"shader file {found} is outside the scene's folder and every shader search path",
                          file=where, hint=f"add its folder with --shader-path {found.parent}")
    if found.suffix.lower() not in SHADER_SUFFIXES:
        raise ShaderError(f"shader file {found.name} is not GLSL ({', '.join(SHADER_SUFFIXES)})", file=where,
                          hint="name a .glsl file (the extension's case does not matter)")
    return found


def load_source(kind: str, path: Path) -> ShaderSource:
    """The file at ``path`` read as a ``kind`` hook: its contract function and uniforms checked."""
    return _load(kind, Path(path).resolve())


@lru_cache(maxsize=256)
def _load(kind: str, path: Path) -> ShaderSource:
    if kind not in HOOKS:
        raise ShaderError(f"unknown shader kind {kind!r}", file=str(path), hint=f"one of {', '.join(HOOKS)}")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ShaderError(f"cannot read shader file: {exc.strerror or exc}", file=str(path),
                          hint="check the file exists and is readable") from exc
    except UnicodeDecodeError as exc:
        raise ShaderError(f"shader file is not UTF-8 text (byte {exc.start})", file=str(path),
                          hint="save it as UTF-8 GLSL") from exc
    if not text.strip():
        raise ShaderError("shader file is empty", file=str(path), hint=f"{HOOKS[kind].describe()}")
    code = _COMMENT.sub(lambda m: "\n" * m.group(0).count("\n"), text)  # keeps line numbers
    _check_contract(kind, path, code)
    uniforms = {m.group(2): UniformDecl(m.group(2), m.group(1), int(m.group(3)) if m.group(3) else None,
                                        code.count("\n", 0, m.start()) + 1) for m in _UNIFORM.finditer(code)}
    names = [m.group(2) for m in _FUNCTION.finditer(code) if m.group(2) != HOOKS[kind].function]
    names += [m.group(1) for m in _CONST.finditer(code)]
    return ShaderSource(kind, path, text, uniforms, tuple(dict.fromkeys(names)))


def _check_contract(kind: str, path: Path, code: str) -> None:
    hook = HOOKS[kind]
    found = [m for m in _FUNCTION.finditer(code) if m.group(2) == hook.function]
    if not found:
        raise ShaderError(f"defines no {hook.function}", file=str(path),
                          hint=f"{hook.describe()} (docs/shaders.md)")
    m = found[0]
    params = tuple(_param_type(p) for p in m.group(3).split(",") if p.strip())
    if m.group(1) != hook.returns or params != hook.params:
        written = f"{m.group(1)} {hook.function}({', '.join(params)})"
        raise ShaderError(f"{hook.function} has the wrong signature: {written}", file=str(path),
                          line=code.count("\n", 0, m.start()) + 1, hint=f"expected {hook.signature}")


def _param_type(param: str) -> str:
    """``inout vec3 x`` -> ``inout vec3``: the qualifiers that matter and the type, no name."""
    words = param.split()
    kept = [w for w in words[:-1] if w not in _QUALIFIERS or w in ("out", "inout")]
    return " ".join(kept)
