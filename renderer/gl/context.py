"""Headless OpenGL through EGL: Mesa llvmpipe on CPU machines, the vendor driver on GPUs."""
from __future__ import annotations

import logging

import moderngl

from ..errors import RenderError

log = logging.getLogger("luces")

REQUIRED_GL = 410


def create_context() -> moderngl.Context:
    """A standalone GL >= 4.1 core context with no window, or a RenderError saying what is missing."""
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL)
    except Exception as exc:  # moderngl/glcontext raise plain Exceptions with the EGL reason
        raise RenderError(
            f"cannot open a headless OpenGL {REQUIRED_GL // 100}.{REQUIRED_GL % 100 // 10} context through EGL: {exc}",
            hint="install Mesa's EGL and llvmpipe (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri "
                 "libgbm1) or the GPU vendor's EGL driver",
        ) from exc
    log.info("GL renderer: %s", renderer_string(ctx))
    return ctx


def renderer_string(ctx: moderngl.Context) -> str:
    info = ctx.info
    return f"{info['GL_RENDERER']} | {info['GL_VERSION']} | {info['GL_VENDOR']}"
