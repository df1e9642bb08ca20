"""A shader bound to a material or a light, as a scene file or a script names it.

The loaders record what the file says (the asset string, the folder it is relative to, the
uniform values); the registry resolves the path against the render's search paths, reads and
checks the file, and checks the values against its uniforms, before the first frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import replace as dataclass_replace
from pathlib import Path

from .source import ShaderSource, load_source, resolve_shader_path
from .uniforms import UniformValue, check_uniforms


@dataclass(frozen=True)
class ShaderBinding:
    """``kind`` (a hook of renderer/usershaders/contract.py) bound at ``where`` (a prim path, or a
    JSON pointer) to the file ``asset``, relative to ``anchor``, with its uniform ``values``."""

    kind: str
    asset: str
    where: str
    anchor: Path | None = None
    values: dict[str, UniformValue] = field(default_factory=dict)

    def resolve(self, search_paths: tuple[Path, ...] = (), remap: dict[str, str] | None = None) -> "ResolvedShader":
        """The file read and checked, and every uniform it declares given a checked value."""
        remap = remap or {}
        replacement = remap.get(self.asset, remap.get(Path(self.asset).name))
        if replacement is not None:  # a render job's choice: its folder is a search path for it
            search_paths = (*search_paths, Path(replacement).parent)
        path = resolve_shader_path(replacement or self.asset, self.anchor, search_paths, self.where)
        source = load_source(self.kind, path)
        return ResolvedShader(self, source, check_uniforms(source, self.values, self.where))

    def with_value(self, value: UniformValue) -> "ShaderBinding":
        return dataclass_replace(self, values={**self.values, value.name: value})


@dataclass(frozen=True)
class ResolvedShader:
    binding: ShaderBinding
    source: ShaderSource
    values: dict[str, UniformValue]  # one per uniform the file declares
