"""The shader-state registry of the original design.

It loads ``shaders/<name>.vert`` / ``.frag`` (extension case-insensitive), resolves ``#include``,
prepends a variant's ``#define`` lines, compiles and links each variant once, and maps driver
errors back to file and line.

It is also the hub of the frame: it holds every light by id, the scene's (registered with their
animation) and the ones scripts create, and what scripts change. A change is an override layered
over the animation, like a USD session layer: it holds on every later frame until cleared.
Enable, disable and delete act on shading and shadows alike. A light has at most one shadow state,
so the shadow calls take the light's id. Every change bumps ``revision`` and the light's own
revision; ``light_states(t)`` evaluates each light once for the frame (renderer/scene/frame.py).
No change recompiles: a light or shadow needing code the compiled variant lacks is refused.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, fields
from dataclasses import replace as dataclass_replace
from itertools import count
from pathlib import Path
from typing import Any

import moderngl
import numpy as np

from ..errors import RenderError, ShaderError, UsageError
from ..plan import missing_features
from ..resources import shaders_dir
from ..scene import DOME, SPHERE, Light, ShadowSettings, Track
from ..scene.frame import LightState, evaluate_light
from .shadows import validate_settings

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


# Light fields a script may override; the rest say what the light is (path, kind) or come with it.
LIGHT_INPUTS = tuple(f.name for f in fields(Light) if f.name not in ("path", "kind", "shadow", "dome", "extracted_from"))
# Shadow settings a script may set; whether the shadow is on is enable_shadow's and disable_shadow's.
SHADOW_SETTINGS = tuple(f.name for f in fields(ShadowSettings) if f.name != "enable")


@dataclass
class RegisteredLight:
    """A light the registry holds: its animation, the script's overrides over it, its switches.

    ``source`` is the scene's Light (with its tracks) or a scripted light's constants; a shadow
    created or updated by a script is part of it. ``shadow_enabled`` is None for a light without a
    shadow state. ``own``: a script made the source or its shadow, so it is not the scene's.
    """

    source: Light
    enabled: bool = True
    overrides: dict[str, Any] = field(default_factory=dict)
    shadow_enabled: bool | None = None
    revision: int = 0
    own: bool = False

    @property
    def scripted(self) -> bool:
        return self.own or bool(self.overrides)


def as_light(values: Any) -> Light:
    """A Light from a Light or from an evaluated light (its values become constant tracks)."""
    if isinstance(values, Light):
        return values
    template = Light("/", SPHERE, Track.constant(np.eye(4)))

    def build(cls: type, data: Any, defaults: Any) -> Any:
        kw = {}
        for f in fields(cls):
            if f.name not in data:
                continue
            value = data[f.name]
            if isinstance(getattr(defaults, f.name), Track):
                value = Track.constant(value)
            elif f.name == "shadow":
                value = build(ShadowSettings, value, defaults.shadow)
            kw[f.name] = value
        return cls(**kw)

    return build(Light, values, template)


def _constants(settings: dict[str, Any], defaults: Any) -> dict[str, Any]:
    """Keyword values as a dataclass holds them: constant tracks where its fields are tracks."""
    return {k: Track.constant(v) if isinstance(getattr(defaults, k), Track) else v for k, v in settings.items()}


@dataclass
class ShaderRegistry:
    ctx: moderngl.Context
    folder: Path = field(default_factory=shaders_dir)
    programs: dict[tuple, moderngl.Program] = field(default_factory=dict)
    compiles: int = 0
    lights: dict[int, RegisteredLight] = field(default_factory=dict)
    revision: int = 0  # bumped by every change to a light or shadow state
    variant: dict[str, Any] = field(default_factory=dict)  # the main pass's #defines: what scripts may use
    shadow_filter: str | None = None  # the render's filter for every shadow, if it sets one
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

    # -- light states ----------------------------------------------------------------------------
    def register_light(self, light: Light) -> int:
        """A scene light with its animation; it gets a shadow state if ``inputs:shadow:enable``
        is on at any of its samples."""
        casts = light.kind != DOME and bool(np.any(light.shadow.enable.values))
        return self._add(RegisteredLight(light, shadow_enabled=True if casts else None))

    def create_light(self, values: Any, enabled: bool = True) -> int:
        """A scripted light (a Light, or an evaluated light as constants); no shadow until
        ``create_shadow``."""
        light = as_light(values)
        self._check_variant(light, casts=False)
        light_id = self._add(RegisteredLight(light, enabled, own=True))
        self._changed(light_id)
        return light_id

    def update_light(self, light_id: int, values: Any = None, /, **inputs: Any) -> None:
        """Override ``inputs`` (Light field names) on every later frame, over the light's animation,
        until ``clear_override``; ``values`` (a Light or evaluated light) replaces the animation itself."""
        entry = self._light(light_id)
        unknown = sorted(set(inputs) - set(LIGHT_INPUTS))
        if unknown:
            raise UsageError(f"light {light_id} ({entry.source.path}) has no input {', '.join(unknown)}",
                             hint=f"update_light takes {', '.join(LIGHT_INPUTS)}")
        if "transform" in inputs:
            inputs["transform"] = _matrix(inputs["transform"], entry.source.path)
        source = entry.source
        if values is not None:
            source = dataclass_replace(as_light(values), shadow=entry.source.shadow)
        self._check_variant(dataclass_replace(source, **_constants({**entry.overrides, **inputs}, source)),
                            casts=entry.shadow_enabled is not None)
        entry.source, entry.own = source, entry.own or values is not None
        entry.overrides.update(inputs)
        self._changed(light_id)

    def clear_override(self, light_id: int, name: str) -> None:
        """Back to the animated value of input ``name``."""
        entry = self._light(light_id)
        if name not in entry.overrides:
            held = ", ".join(sorted(entry.overrides)) or "none"
            raise UsageError(f"light {light_id} ({entry.source.path}) has no override of {name!r}",
                             hint=f"its overrides: {held}")
        del entry.overrides[name]
        self._changed(light_id)

    def clear_overrides(self, light_id: int) -> None:
        """Back to the light's animation for every input."""
        self._light(light_id).overrides.clear()
        self._changed(light_id)

    def delete_light(self, light_id: int) -> None:
        """The light and its shadow state go; its shadow tiles are freed before the next frame."""
        self._light(light_id)
        del self.lights[light_id]
        self.revision += 1

    def enable_light(self, light_id: int) -> None:
        self._light(light_id).enabled = True
        self._changed(light_id)

    def disable_light(self, light_id: int) -> None:
        """No shading and no shadow tiles for the light until ``enable_light``."""
        self._light(light_id).enabled = False
        self._changed(light_id)

    # -- shadow states (one per light, named by the light's id) ----------------------------------
    def create_shadow(self, light_id: int, **settings: Any) -> None:
        """Make the light cast from the next frame, with ``settings`` (ShadowSettings fields) over
        its own (the scene's, or the defaults)."""
        entry = self._light(light_id)
        if entry.shadow_enabled is not None:
            raise UsageError(f"light {light_id} ({entry.source.path}) already has a shadow",
                             hint="change it with update_shadow, or delete_shadow first")
        if entry.source.kind == DOME:
            raise UsageError(f"light {light_id} ({entry.source.path}) is a DomeLight: it casts no shadow map",
                             hint="domes shadow through luces:sh:shadowed in the scene")
        self._set_shadow(light_id, entry, dict(settings, enable=True))
        entry.shadow_enabled = True
        self._changed(light_id)

    def update_shadow(self, light_id: int, **settings: Any) -> None:
        """Change the light's shadow settings from the next frame."""
        self._set_shadow(light_id, self._shadowed(light_id), settings)
        self._changed(light_id)

    def delete_shadow(self, light_id: int) -> None:
        """No shadow for the light; its tiles are freed before the next frame."""
        self._shadowed(light_id).shadow_enabled = None
        self._changed(light_id)

    def enable_shadow(self, light_id: int) -> None:
        self._shadowed(light_id).shadow_enabled = True
        self._changed(light_id)

    def disable_shadow(self, light_id: int) -> None:
        """No shadow tiles for the light (it still shades) until ``enable_shadow``."""
        self._shadowed(light_id).shadow_enabled = False
        self._changed(light_id)

    def light_states(self, t: float) -> tuple[LightState, ...]:
        """Every registered light at time ``t``, each evaluated once, in registration order."""
        return tuple(evaluate_light(i, e.source, e.overrides, e.enabled, e.shadow_enabled, t, e.revision, e.scripted)
                     for i, e in self.lights.items())

    def _set_shadow(self, light_id: int, entry: RegisteredLight, settings: dict[str, Any]) -> None:
        unknown = sorted(set(settings) - set(SHADOW_SETTINGS) - {"enable"})
        if unknown:
            raise UsageError(f"light {light_id} ({entry.source.path}) has no shadow setting {', '.join(unknown)}",
                             hint=f"shadows take {', '.join(SHADOW_SETTINGS)}")
        shadow = dataclass_replace(entry.source.shadow, **_constants(settings, entry.source.shadow))
        validate_settings(shadow, entry.source.path)
        source = dataclass_replace(entry.source, shadow=shadow)
        self._check_variant(source, casts=True)
        entry.source, entry.own = source, True

    def _check_variant(self, light: Light, casts: bool) -> None:
        """A light or shadow that needs code the main pass was not compiled with is refused:
        compiling it in would be a recompile mid-sequence."""
        missing = missing_features(self.variant, light, casts, self.shadow_filter)
        if missing:
            raise RenderError(f"{light.path} needs shader code this render did not compile: {', '.join(missing)}",
                              hint="give the Renderer script_shadows=True to compile every shadow filter in, "
                                   "or author such a light in the scene")

    def _add(self, entry: RegisteredLight) -> int:
        light_id = next(self._ids)
        self.lights[light_id] = entry
        return light_id

    def _changed(self, light_id: int) -> None:
        self.revision += 1
        self.lights[light_id].revision = self.revision

    def _light(self, light_id: int) -> RegisteredLight:
        if light_id not in self.lights:
            known = ", ".join(str(i) for i in self.lights) or "none"
            raise UsageError(f"no light with id {light_id!r}", hint=f"light ids: {known}")
        return self.lights[light_id]

    def _shadowed(self, light_id: int) -> RegisteredLight:
        entry = self._light(light_id)
        if entry.shadow_enabled is None:
            raise UsageError(f"light {light_id} ({entry.source.path}) has no shadow",
                             hint="create_shadow(light_id, ...) makes it cast")
        return entry


def _matrix(value: Any, where: str) -> np.ndarray:
    m = np.asarray(value, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise UsageError(f"transform for {where} is not a finite 4x4 matrix", hint="a column-vector light-to-world")
    return m
