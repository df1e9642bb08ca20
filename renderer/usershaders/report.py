"""The user shaders a scene binds, resolved and checked, as JSON-ready data: what ``luces inspect``
lists and ``luces validate`` checks (every error render would raise before compiling)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ..scene import Scene


def user_shader_report(scene: Scene, search_paths: tuple[Path, ...] = (),
                       remap: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """One entry per binding: hook, file, where it is bound, and each uniform's type and source."""
    out = []
    for owner in (*scene.materials, *scene.lights):
        for kind, binding in owner.shaders.items():
            shader = binding.resolve(search_paths, remap)
            uniforms = {}
            for name, decl in shader.source.uniforms.items():
                value = shader.values[name]
                uniforms[name] = {"type": decl.glsl_type + (f"[{decl.count}]" if decl.count else ""),
                                  "from": value.where,
                                  "animated": bool(value.track is not None and value.track.is_animated)}
            out.append({"kind": kind, "file": str(shader.source.path), "bound_at": binding.where,
                        "uniforms": uniforms})
    return out
