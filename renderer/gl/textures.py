"""Every texture the main pass samples, read with OpenImageIO: the images of material textures
(UsdUVTexture, docs/textures.md) and of user shaders' ``sampler2D`` uniforms, in one cache.

Each image is read and uploaded once per render (the cache lives as long as the Renderer, so once
per sequence), keyed by its content hash, mipmapped, with trilinear filtering and the GL's
anisotropy where it has it (``RenderSettings.texture_anisotropy``; by default 16, but 1 on
llvmpipe: its anisotropic filter blurs magnified textures: a 2x2 slide magnified 14x took 23% of
each texel centre's value from its neighbour, against 2% with bilinear); bytes count in the counters and in ``resident_bytes``.

Material images: raw 8-bit ones are kept as RGBA8 (exact); every other one, sRGB 8-bit included,
is decoded here to linear half floats. Not the GL's sRGB formats: llvmpipe's sRGB decode is off by
up to 1.1e-3, and 8-bit linear would band in the darks; the price is 8 bytes a texel. They are uploaded at the size the texture plan
(renderer/plan/textures.py) gives them under the texture budget; a UDIM image is one atlas of its
tiles. User-shader images keep their rule: integer images are taken as sRGB and decoded to linear
unless the file says it is linear, as environment maps are, and uploaded as float.
"""
from __future__ import annotations

import hashlib
import time
from pathlib import Path

import moderngl
import numpy as np
import OpenImageIO as oiio

from ..errors import RenderError, SceneError
from ..lighting.envmap import ImageUnreadable, is_display_encoded, read_pixels, srgb_to_linear
from ..plan.textures import downsampled
from ..scene.model import TextureImage
from .counters import Counters

_SRGB_8BIT = srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)


def _read_encoded(path: Path) -> tuple[np.ndarray, oiio.ImageSpec]:
    """The file's pixels as stored (no transfer curve undone), float32 RGBA, bottom row first (the
    GL's t = 0). One channel: grey as RGB, alpha 1; two: grey and alpha (UsdUVTexture's rule)."""
    data, spec = read_pixels(path, 4)
    channels = data.shape[2]
    if channels < 3:
        data = np.concatenate([np.repeat(data[..., :1], 3, axis=2), data[..., 1:2] if channels == 2 else
                               np.ones_like(data[..., :1])], axis=2)
    elif channels == 3:
        data = np.concatenate([data, np.ones_like(data[..., :1])], axis=2)
    return np.ascontiguousarray(data[::-1]), spec


def read_rgba(path: Path, uniform: str) -> np.ndarray:
    """A user shader's image as linear float32 RGBA, bottom row first (as the GL's t = 0)."""
    try:
        data, spec = _read_encoded(path)
    except ImageUnreadable as problem:
        raise SceneError(f"texture for uniform {uniform!r} {problem}", file=str(path),
                         hint="use an EXR, PNG, JPEG or TIFF file (a truncated file cannot be decoded)") from None
    if is_display_encoded(spec):
        data[..., :3] = srgb_to_linear(data[..., :3])
    return data


def _resize(rgba: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``rgba`` (H, W, 4 float32) filtered to ``size`` (w, h) by OpenImageIO."""
    h, w = rgba.shape[:2]
    if (w, h) == tuple(size):
        return rgba
    source = oiio.ImageBuf(oiio.ImageSpec(w, h, 4, oiio.FLOAT))
    source.set_pixels(oiio.ROI(), np.ascontiguousarray(rgba, dtype=np.float32))
    out = oiio.ImageBufAlgo.resize(source, roi=oiio.ROI(0, size[0], 0, size[1], 0, 1, 0, 4))
    return np.asarray(out.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(size[1], size[0], 4)


def image_pixels(image: TextureImage, level: int) -> np.ndarray:
    """The GPU texels of ``image`` halved ``level`` times: float32 RGBA, bottom row first, a UDIM
    image's tiles side by side (tile 1001 at the bottom left, missing tiles black), linear (sRGB
    decoded first, so that resizing averages light). Raises ImageUnreadable."""
    tile_w, tile_h = downsampled(image, level)
    cols, rows = image.udim_grid
    atlas = np.zeros((rows * tile_h, cols * tile_w, 4), dtype=np.float32)
    for number, path in image.tiles:
        data, _ = _read_encoded(Path(path))
        if image.srgb and image.eight_bit:  # a table of the 256 codes: the curve per texel costs seconds at 2k
            data[..., :3] = _SRGB_8BIT[np.round(data[..., :3] * 255.0).astype(np.uint8)]
        elif image.srgb:
            data[..., :3] = srgb_to_linear(data[..., :3])
        data = _resize(data, (tile_w, tile_h))
        col, row = ((number - 1001) % 10, (number - 1001) // 10) if number else (0, 0)
        atlas[row * tile_h:(row + 1) * tile_h, col * tile_w:(col + 1) * tile_w] = data
    return atlas


class TextureCache:
    """One GL texture per image content, made on first use, kept for the render."""

    def __init__(self, ctx: moderngl.Context, counters: Counters, levels: dict[str, int] | None = None,
                 anisotropy: float | None = None) -> None:
        if anisotropy is None:  # the GL clamps 16 to its own
            anisotropy = 1.0 if "llvmpipe" in ctx.info["GL_RENDERER"] else 16.0
        self.ctx, self.counters, self.anisotropy = ctx, counters, float(anisotropy)
        self.levels = levels or {}  # material image digest -> times halved (the texture plan's)
        self._textures: dict[str, moderngl.Texture] = {}
        self._file_keys: dict[Path, str] = {}  # a user shader's image file -> its content key
        self.resident_bytes = 0  # GPU bytes of the textures made, mip chains included
        self.upload_seconds = 0.0  # reading, resizing and uploading

    def get(self, path: Path, uniform: str) -> moderngl.Texture:
        """A user shader's image (float RGBA, linear)."""
        key = self._file_keys.get(path)
        if key is None:  # hashed once per render, not on every frame that binds it
            key = self._file_keys[path] = ("file:" + hashlib.sha1(Path(path).read_bytes()).hexdigest()
                                           if Path(path).is_file() else str(path))
        texture = self._textures.get(key)
        if texture is None:
            rgba = read_rgba(path, uniform)
            texture = self._make((rgba.shape[1], rgba.shape[0]), rgba.astype(np.float32).tobytes(), "f4", None, 16)
            self._textures[key] = texture
        return texture

    def material(self, image: TextureImage, where: str) -> moderngl.Texture:
        """A material texture's image at its planned size (``where``: the UsdUVTexture, for errors)."""
        texture = self._textures.get(image.digest)
        if texture is None:
            start = time.perf_counter()
            try:
                texels = image_pixels(image, self.levels.get(image.digest, 0))
            except ImageUnreadable as problem:  # the header read at load time, the pixels do not
                raise RenderError(f"{where}: texture {image.tiles[0][1]} {problem}",
                                  hint="the file may be truncated: re-export it") from None
            size = (texels.shape[1], texels.shape[0])
            if image.eight_bit and not image.srgb:  # the bytes as they were: exact
                data = np.round(np.clip(texels, 0.0, 1.0) * 255.0).astype(np.uint8).tobytes()
                texture = self._make(size, data, "f1", None, 4)
            else:
                texture = self._make(size, texels.astype(np.float16).tobytes(), "f2", None, 8)
            self._textures[image.digest] = texture
            self.upload_seconds += time.perf_counter() - start
        return texture

    def _make(self, size: tuple[int, int], data: bytes, dtype: str, internal_format: int | None,
              texel_bytes: int) -> moderngl.Texture:
        extra = {"internal_format": internal_format} if internal_format is not None else {}
        texture = self.ctx.texture(size, 4, data, dtype=dtype, **extra)
        texture.build_mipmaps()
        texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        texture.anisotropy = self.anisotropy  # clamped to what the GL offers
        self.counters.bytes_uploaded += len(data)
        self.resident_bytes += (size[0] * size[1] * texel_bytes * 4) // 3
        return texture

    def release(self) -> None:
        for texture in self._textures.values():
            texture.release()
        self._textures.clear()
