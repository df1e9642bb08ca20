"""User shaders: the three hook contracts, the files that implement them, and their uniforms.

Pure (no GL): the loaders, ``luces validate`` and ``luces inspect`` read shader files and check
their uniforms against the scene's data without a context; renderer/gl/registry.py compiles them.
"""
from .contract import HOOKS, LIGHT, SHADOW_FILTER, SURFACE, Hook
from .source import ShaderSource, load_source, resolve_shader_path

__all__ = ["HOOKS", "LIGHT", "SHADOW_FILTER", "SURFACE", "Hook", "ShaderSource", "load_source", "resolve_shader_path"]
