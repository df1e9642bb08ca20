"""The main pass's depth buffer: reversed float depth where the GL offers it, else 24-bit fixed point.

A perspective camera's depth is a/z + b, so fixed-point depth spends its steps near the camera: a
24-bit buffer resolves z^2 / (near 2^24), 17 mm at 5 m for a 1e-4 m near plane. Reversed depth
(near at 1, far at 0, with glClipControl's 0..1 range) stored as float32 spends float's exponent
exactly there instead, so the step is about 2^-24 of the depth at every distance. That needs
glClipControl (GL 4.5 or ARB_clip_control) and a GL_DEPTH_COMPONENT32F buffer (multisampled with
MSAA); moderngl wraps neither, so those calls go through ctypes (renderer/gl/entry_points.py).
Without them the main pass keeps GL's default depth, in 24 bits.

Only the main pass uses this: shadow maps keep GL's default mapping, which their lookups assume,
so the clip-control state is set for the main pass and restored after it.
"""
from __future__ import annotations

import ctypes
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import moderngl
import numpy as np

from .entry_points import gl_function

GL_RENDERBUFFER = 0x8D41
GL_DEPTH_COMPONENT32F = 0x8CAC
GL_LOWER_LEFT = 0x8CA1
GL_NEGATIVE_ONE_TO_ONE = 0x935E
GL_ZERO_TO_ONE = 0x935F

# Clip coordinates (x, y, z, w) with GL's z in -w..w, mapped to z' = (w - z) / 2 in 0..w: near
# (z = -w) goes to 1 and far (z = w) to 0.
_REVERSE_Z = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -0.5, 0.5], [0.0, 0.0, 0.0, 1.0]])


def _gl_functions() -> dict[str, Any] | None:
    """The three entry points reversed depth needs, or None where one is missing."""
    uint, sizei = ctypes.c_uint, ctypes.c_int
    functions = {"glClipControl": gl_function("glClipControl", uint, uint),
                 "glBindRenderbuffer": gl_function("glBindRenderbuffer", uint, uint),
                 "glRenderbufferStorageMultisample": gl_function("glRenderbufferStorageMultisample", uint, sizei,
                                                                 uint, sizei, sizei)}
    return functions if all(functions.values()) else None


def reversed_depth_available(ctx: moderngl.Context) -> bool:
    """Whether this GL has glClipControl and float depth (and EGL hands out their entry points)."""
    has_clip_control = ctx.version_code >= 450 or "GL_ARB_clip_control" in ctx.extensions
    return has_clip_control and _gl_functions() is not None


class MainDepth:
    """The depth attachment of the main pass and the GL state that goes with it."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], reversed_float: bool, samples: int = 1) -> None:
        """``samples``: per pixel, for MSAA (renderer/gl/msaa.py); 1 is a plain buffer."""
        self.ctx = ctx
        self.reversed = reversed_float and reversed_depth_available(ctx)
        self.renderbuffer = ctx.depth_renderbuffer(size, samples=samples if samples > 1 else 0)
        if self.reversed:  # the same renderbuffer object, its storage made float (0 samples: single-sampled)
            gl = _gl_functions()
            gl["glBindRenderbuffer"](GL_RENDERBUFFER, self.renderbuffer.glo)
            gl["glRenderbufferStorageMultisample"](GL_RENDERBUFFER, samples if samples > 1 else 0,
                                                   GL_DEPTH_COMPONENT32F, *size)
            gl["glBindRenderbuffer"](GL_RENDERBUFFER, 0)
        self.clear_value = 0.0 if self.reversed else 1.0

    @property
    def description(self) -> str:
        return "reversed float32" if self.reversed else "fixed 24-bit"

    def clip_matrix(self, view_projection: np.ndarray) -> np.ndarray:
        """The camera's GL view-projection as the main pass's vertex shader must get it."""
        return _REVERSE_Z @ view_projection if self.reversed else view_projection

    @contextmanager
    def state(self) -> Iterator[None]:
        """Depth test (and, when reversed, clip control and a greater-than test) for one main pass."""
        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        if not self.reversed:
            yield
            return
        clip_control = _gl_functions()["glClipControl"]
        clip_control(GL_LOWER_LEFT, GL_ZERO_TO_ONE)
        ctx.depth_func = ">"
        try:
            yield
        finally:
            ctx.depth_func = "<"
            clip_control(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE)
