"""Images bound to user shaders' ``sampler2D`` uniforms, read with OpenImageIO.

Each file is read and uploaded once per render, mipmapped, with trilinear filtering and the
GL's anisotropy where it has it, except on llvmpipe: its anisotropic filter blurs magnified
textures (measured: a 2x2 slide magnified 14x took 23% of each texel centre's value from its
neighbour, against 2% with bilinear), so there textures are trilinear only. Bytes count in the
counters. Integer images are taken as sRGB
and decoded to linear unless the file says it is linear, as environment maps are.
"""
from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
import OpenImageIO as oiio

from ..errors import SceneError
from ..lighting.envmap import srgb_to_linear
from .counters import Counters

_INTEGER = (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16)


def read_rgba(path: Path, uniform: str) -> np.ndarray:
    """The image as linear float32 RGBA, bottom row first (as the GL's t = 0)."""
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise SceneError(f"texture for uniform {uniform!r} cannot be read: {oiio.geterror()}", file=str(path),
                         hint="use an EXR, PNG, JPEG or TIFF file")
    try:
        spec = image.spec()
        pixels = image.read_image(0, 0, 0, min(spec.nchannels, 4), "float")
        error = oiio.geterror() if pixels is None else ""
    finally:
        image.close()
    if pixels is None:
        raise SceneError(f"texture for uniform {uniform!r} cannot be decoded: {error}", file=str(path),
                         hint="the file may be truncated")
    data = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, -1)
    colorspace = spec.get_string_attribute("oiio:ColorSpace").lower()
    if spec.format.basetype in _INTEGER and not colorspace.startswith(("lin", "raw")):
        data[..., :3] = srgb_to_linear(data[..., :3])
    channels = data.shape[2]
    if channels < 3:
        data = np.concatenate([np.repeat(data[..., :1], 3, axis=2), data[..., 1:2] if channels == 2 else
                               np.ones_like(data[..., :1])], axis=2)
    elif channels == 3:
        data = np.concatenate([data, np.ones_like(data[..., :1])], axis=2)
    return np.ascontiguousarray(data[::-1])


class TextureCache:
    """One GL texture per image file, made on first use."""

    def __init__(self, ctx: moderngl.Context, counters: Counters) -> None:
        self.ctx, self.counters = ctx, counters
        self._textures: dict[Path, moderngl.Texture] = {}
        self.anisotropy = 1.0 if "llvmpipe" in ctx.info["GL_RENDERER"] else 16.0  # the GL clamps 16 to its own

    def get(self, path: Path, uniform: str) -> moderngl.Texture:
        texture = self._textures.get(path)
        if texture is None:
            rgba = read_rgba(path, uniform)
            texture = self.ctx.texture((rgba.shape[1], rgba.shape[0]), 4, rgba.astype(np.float32).tobytes(),
                                       dtype="f4")
            texture.build_mipmaps()
            texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            texture.anisotropy = self.anisotropy
            self.counters.bytes_uploaded += rgba.nbytes
            self._textures[path] = texture
        return texture

    def release(self) -> None:
        for texture in self._textures.values():
            texture.release()
        self._textures.clear()
