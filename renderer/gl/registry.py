"""The shader-state registry of the original design.

It loads ``shaders/<name>.vert`` / ``.frag`` (extension case-insensitive), resolves ``#include``,
prepends a variant's ``#define`` lines, compiles and links each variant once, and maps driver
errors back to file and line. It also holds the light and shadow states scripts and the frame loop
create, update, delete, enable and disable by id.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from itertools import count
from pathlib import Path
from typing import Any

import moderngl

from ..errors import ShaderError
from ..resources import shaders_dir

GLSL_VERSION = "#version 410 core"
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
# Mesa: "0:12(5): error: ..."; NVIDIA: "0(12) : error ..."; AMD/Intel: "ERROR: 0:12: ...".
_LOG_LINE = re.compile(r"(\d+)[:(](\d+)")


@dataclass
class _Source:
    text: str
    files: list[Path]  # index = GLSL source-string number used in #line


def find_stage_file(folder: Path, name: str, stage: str) -> Path:
    """``name.vert`` / ``name.frag`` in ``folder``, matching the extension case-insensitively."""
    matches = [p for p in folder.iterdir() if p.is_file() and p.stem == name and p.suffix.lower() == f".{stage}"]
    if not matches:
        raise ShaderError(f"no {stage} shader named {name!r}", file=str(folder / f"{name}.{stage}"),
                          hint=f"put {name}.{stage} in {folder}")
    return matches[0]


def _read(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ShaderError(f"cannot read shader: {exc}", file=str(path), hint="check the file exists and is readable") \
            from exc
    if not text.strip():
        raise ShaderError("shader file is empty", file=str(path), hint="restore its GLSL source")
    return text


def assemble(path: Path, defines: dict[str, Any], include_dir: Path) -> _Source:
    """Full GLSL text of one stage with ``#line`` markers so logs point at the right file."""
    files: list[Path] = []
    header = [GLSL_VERSION] + [f"#define {k} {v}".rstrip() for k, v in sorted(defines.items())]

    def expand(p: Path, stack: tuple[Path, ...]) -> list[str]:
        if p in stack:
            raise ShaderError("circular #include", file=str(p), hint=" -> ".join(str(s.name) for s in stack))
        number = len(files)
        files.append(p)
        out = [f"#line 1 {number}"]
        for lineno, line in enumerate(_read(p).splitlines(), start=1):
            m = _INCLUDE.match(line)
            if m:
                target = include_dir / m.group(1)
                if not target.exists():
                    raise ShaderError(f"#include \"{m.group(1)}\" not found in {include_dir}", file=str(p), line=lineno)
                out.extend(expand(target, stack + (p,)))
                out.append(f"#line {lineno + 1} {number}")
            else:
                out.append(line)
        return out

    body = expand(path, ())
    return _Source("\n".join(header + body) + "\n", files)


def _first_location(log: str, sources: list[_Source]) -> tuple[str, int | None]:
    for line in log.splitlines():
        m = _LOG_LINE.search(line)
        if m:
            string_no, lineno = int(m.group(1)), int(m.group(2))
            for src in sources:
                if string_no < len(src.files):
                    return str(src.files[string_no]), lineno
    return str(sources[0].files[0]), None


@dataclass
class LightState:
    """A light as the frame loop uploads it: the evaluated light and whether it is on."""

    values: Any
    enabled: bool = True


@dataclass
class ShadowState:
    """Shadow-map settings of one light (resolution, filter, ...) and whether its pass runs."""

    light_id: int
    settings: Any
    enabled: bool = True


@dataclass
class ShaderRegistry:
    ctx: moderngl.Context
    folder: Path = field(default_factory=shaders_dir)
    programs: dict[tuple, moderngl.Program] = field(default_factory=dict)
    compiles: int = 0
    lights: dict[int, LightState] = field(default_factory=dict)
    shadows: dict[int, ShadowState] = field(default_factory=dict)
    _ids: Any = field(default_factory=lambda: count(1))

    # -- programs ------------------------------------------------------------------------------
    def program(self, name: str, defines: dict[str, Any] | None = None) -> moderngl.Program:
        """The linked program for ``name`` with ``defines``; compiled on first request only."""
        defines = dict(defines or {})
        key = (name, tuple(sorted(defines.items())))
        if key not in self.programs:
            self.programs[key] = self._compile(name, defines)
        return self.programs[key]

    def _compile(self, name: str, defines: dict[str, Any]) -> moderngl.Program:
        include_dir = self.folder / "include"
        vert = assemble(find_stage_file(self.folder, name, "vert"), defines, include_dir)
        frag = assemble(find_stage_file(self.folder, name, "frag"), defines, include_dir)
        try:
            program = self.ctx.program(vertex_shader=vert.text, fragment_shader=frag.text)
        except moderngl.Error as exc:
            log = str(exc)
            stage_sources = [frag, vert] if "fragment_shader" in log.split("\n", 1)[0] else [vert, frag]
            file, line = _first_location(log, stage_sources)
            detail = next((ln.strip() for ln in log.splitlines() if "error" in ln.lower()), log.strip()[:200])
            raise ShaderError(f"GLSL compile/link failed: {detail}", file=file, line=line, log=log,
                              hint="fix the shader source; --debug shows the full driver log") from exc
        self.compiles += 1
        return program

    # -- light and shadow states ---------------------------------------------------------------
    def create_light(self, values: Any, enabled: bool = True) -> int:
        light_id = next(self._ids)
        self.lights[light_id] = LightState(values, enabled)
        return light_id

    def update_light(self, light_id: int, values: Any) -> None:
        self._light(light_id).values = values

    def delete_light(self, light_id: int) -> None:
        self._light(light_id)
        del self.lights[light_id]
        for shadow_id in [s for s, st in self.shadows.items() if st.light_id == light_id]:
            del self.shadows[shadow_id]

    def enable_light(self, light_id: int) -> None:
        self._light(light_id).enabled = True

    def disable_light(self, light_id: int) -> None:
        self._light(light_id).enabled = False

    def enabled_lights(self) -> list[tuple[int, LightState]]:
        return [(i, s) for i, s in self.lights.items() if s.enabled]

    def create_shadow(self, light_id: int, settings: Any, enabled: bool = True) -> int:
        self._light(light_id)
        shadow_id = next(self._ids)
        self.shadows[shadow_id] = ShadowState(light_id, settings, enabled)
        return shadow_id

    def update_shadow(self, shadow_id: int, settings: Any) -> None:
        self._shadow(shadow_id).settings = settings

    def delete_shadow(self, shadow_id: int) -> None:
        self._shadow(shadow_id)
        del self.shadows[shadow_id]

    def enable_shadow(self, shadow_id: int) -> None:
        self._shadow(shadow_id).enabled = True

    def disable_shadow(self, shadow_id: int) -> None:
        self._shadow(shadow_id).enabled = False

    def _light(self, light_id: int) -> LightState:
        if light_id not in self.lights:
            raise KeyError(f"no light state with id {light_id}")
        return self.lights[light_id]

    def _shadow(self, shadow_id: int) -> ShadowState:
        if shadow_id not in self.shadows:
            raise KeyError(f"no shadow state with id {shadow_id}")
        return self.shadows[shadow_id]
