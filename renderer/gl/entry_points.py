"""GL entry points moderngl does not wrap, looked up through eglGetProcAddress.

The pointers belong to the EGL context that is current (the one renderer/gl/context.py made);
callers check the GL version or extension that provides a function before they use it.
"""
from __future__ import annotations

import ctypes
import ctypes.util
from functools import cache
from typing import Any, Callable


@cache
def _egl() -> Any | None:
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(name)
    except OSError:
        return None
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    return egl


@cache
def gl_function(symbol: str, *argtypes: Any) -> Callable[..., None] | None:
    """``symbol`` (a void GL function taking ``argtypes``) as a ctypes callable, or None when EGL or
    the symbol is missing."""
    egl = _egl()
    address = egl.eglGetProcAddress(symbol.encode()) if egl is not None else None
    return ctypes.CFUNCTYPE(None, *argtypes)(address) if address else None
