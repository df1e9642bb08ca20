"""Headless OpenGL through EGL: Mesa llvmpipe on CPU machines, the vendor driver on GPUs."""
from __future__ import annotations

import logging
import os

import moderngl

from ..errors import RenderError, UsageError

log = logging.getLogger("luces")

REQUIRED_GL = 410
DEVICE_VARIABLE = "LUCES_EGL_DEVICE"


def egl_device(device: int | None = None) -> int | None:
    """The EGL device to render on: ``device`` if given, else $LUCES_EGL_DEVICE, else None (the
    default display). One GPU per worker on a multi-GPU node is chosen this way."""
    if device is not None:
        return device
    text = os.environ.get(DEVICE_VARIABLE, "").strip()
    if not text:
        return None
    if not text.isdigit():
        raise UsageError(f"{DEVICE_VARIABLE}={text!r} is not an EGL device index",
                         hint="set it to 0, 1, ... (the order EGL enumerates the devices in), or unset it")
    return int(text)


def create_context(device: int | None = None) -> moderngl.Context:
    """A standalone GL >= 4.1 core context with no window, or a RenderError saying what is missing.
    ``device``: the index of an EGL device (EGL_EXT_device_enumeration) instead of the default display."""
    try:
        if device is None:
            ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL)
        else:
            ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL, device_index=device)
    except Exception as exc:  # moderngl/glcontext raise plain Exceptions with the EGL reason
        if device is not None and "device index" in str(exc):
            raise RenderError(f"no EGL device {device}: {exc}",
                              hint=f"choose one of the devices EGL lists with --gpus or {DEVICE_VARIABLE}") from exc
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
