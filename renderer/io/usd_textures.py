"""UsdPreviewSurface inputs driven by UsdUVTexture networks (docs/textures.md).

Follows a connected input through node graphs to its UsdUVTexture, and that texture's ``st``
through UsdTransform2d nodes to the UsdPrimvarReader_float2 that names the primvar. Each file is
checked here, by its header only (size, channels, bit depth, colour space and wrap metadata), and
hashed; the pixels are read once, at upload (renderer/gl/textures.py). A texture that cannot be
used is a located warning and its fallback is used, or an error when loading ``strict``.
"""
from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import Any

import OpenImageIO as oiio
from pxr import Sdf, UsdShade

from ..errors import SceneError
from ..scene.model import CHANNELS, WRAPS, Texture, TextureImage
from .usd_shaders import asset_file

UDIM = "<UDIM>"
# OIIO's "wrapmodes" metadata words -> UsdUVTexture wrap modes (for wrapS/wrapT = useMetadata)
_OIIO_WRAPS = {"periodic": "repeat", "mirror": "mirror", "clamp": "clamp", "black": "black"}


class TextureUnusable(Exception):
    """Why a texture cannot be drawn (the caller warns, or raises when strict)."""


def value_source(inp: UsdShade.Input) -> tuple[UsdShade.Shader, str] | None:
    """(shader, output name) whose output ``inp`` reads, through node graphs; None when it
    reads a value (unconnected, or connected to an interface input holding one)."""
    for attr in inp.GetValueProducingAttributes():
        if UsdShade.Output.IsOutput(attr):
            shader = UsdShade.Shader(attr.GetPrim())
            if shader:
                return shader, UsdShade.Output(attr).GetBaseName()
    return None


def _input_value(shader: UsdShade.Shader, name: str, default: Any) -> Any:
    """An input's value, read through node-graph interface connections; ``default`` when unset."""
    inp = shader.GetInput(name)
    if not inp:
        return default
    for attr in inp.GetValueProducingAttributes():
        if not UsdShade.Output.IsOutput(attr) and attr.HasValue():
            return attr.Get()
    return default


def shader_id(shader: UsdShade.Shader) -> str:
    return str(shader.GetIdAttr().Get() or "")


class TextureReader:
    """Reads the textures of one stage; ``warnings`` is the loader's list."""

    def __init__(self, file: str, strict: bool, warnings: list[str]) -> None:
        self.file, self.strict, self.warnings = file, strict, warnings
        self._images: dict[tuple, TextureImage] = {}

    def read(self, surface: UsdShade.Shader, name: str, source: tuple[UsdShade.Shader, str]
             ) -> tuple[Texture | None, tuple[float, ...] | None]:
        """(texture, None) for the UsdUVTexture behind input ``name`` of ``surface``; or
        (None, fallback) when it cannot be drawn: the texture's fallback, channel-selected (None:
        its fallback is not authored, and the input's own value is used)."""
        node, output = source
        where = f"{surface.GetPath()}.inputs:{name}"
        if shader_id(node) != "UsdUVTexture":
            self.warnings.append(f"{where} is connected to {node.GetPath()} ({shader_id(node) or 'no info:id'}), "
                                 "not a UsdUVTexture: using the input's value")
            return None, None
        channel = output if output in CHANNELS else "rgb"
        if output not in CHANNELS:
            self.warnings.append(f"{where}: output {output!r} of {node.GetPath()} is not one of "
                                 f"{', '.join(CHANNELS)}; reading rgb")
        fallback = _input_value(node, "fallback", None)
        picked = None if fallback is None else _pick(tuple(float(v) for v in fallback), channel)
        try:
            image = self.image(node)
        except TextureUnusable as problem:
            text = f"{node.GetPath()} ({where}): {problem}"
            if self.strict:
                raise SceneError(f"texture for inputs:{name}: {problem}", file=self.file,
                                 where=str(node.GetPath()),
                                 hint="fix or add the texture file, or load without --strict to draw the fallback")
            used = "its fallback" if picked is not None else "the input's value"
            self.warnings.append(f"{text}; using {used} instead")
            return None, picked
        texture = Texture(image=image, where=str(node.GetPath()), channel=channel,
                          wrap=(self.wrap(node, "wrapS", image), self.wrap(node, "wrapT", image)),
                          scale=_four(_input_value(node, "scale", (1.0, 1.0, 1.0, 1.0))),
                          bias=_four(_input_value(node, "bias", (0.0, 0.0, 0.0, 0.0))),
                          **self.coordinates(node))
        return texture, None

    def coordinates(self, node: UsdShade.Shader) -> dict[str, Any]:
        """st_transform (UsdTransform2d nodes composed, outermost last) and the primvar name."""
        matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        st = node.GetInput("st")
        source = value_source(st) if st else None
        seen = 0
        while source is not None and shader_id(source[0]) == "UsdTransform2d" and seen < 16:
            transform = source[0]
            matrix = _compose(_transform2d(transform), matrix)
            inner = transform.GetInput("in")
            source = value_source(inner) if inner else None
            seen += 1
        if source is None or shader_id(source[0]) not in ("UsdPrimvarReader_float2", "UsdPrimvarReader_float3"):
            what = "not connected" if source is None else f"connected to {source[0].GetPath()}"
            self.warnings.append(f"{node.GetPath()}.inputs:st is {what}, not to a UsdPrimvarReader_float2: "
                                 "reading primvar st")
            return {"st_transform": matrix, "primvar": "st"}
        varname = str(_input_value(source[0], "varname", "") or "st")
        return {"st_transform": matrix, "primvar": varname}

    def wrap(self, node: UsdShade.Shader, name: str, image: TextureImage) -> str:
        """wrapS / wrapT; useMetadata (the default) reads the file's wrap modes, else repeat."""
        mode = str(_input_value(node, name, "useMetadata"))
        if mode == "useMetadata":
            return self._metadata_wrap(image, 0 if name == "wrapS" else 1)
        if mode not in WRAPS:
            self.warnings.append(f"{node.GetPath()}.inputs:{name} is {mode!r}, not one of {', '.join(WRAPS)} "
                                 "or useMetadata; using repeat")
            return "repeat"
        return mode

    def image(self, node: UsdShade.Shader) -> TextureImage:
        """The TextureImage of a UsdUVTexture's inputs:file (its tiles, when the path has <UDIM>)."""
        inp = node.GetInput("file")
        attr = None
        if inp:
            attrs = [a for a in inp.GetValueProducingAttributes() if not UsdShade.Output.IsOutput(a)]
            attr = attrs[0] if attrs else None
        value = attr.Get() if attr is not None and attr.HasValue() else None
        if not isinstance(value, Sdf.AssetPath) or not value.path:
            raise TextureUnusable("inputs:file names no file")
        asset, anchor = asset_file(attr, self.file)
        path = anchor / asset  # as written, beside its layer, where USD resolved nothing (UDIM patterns)
        if UDIM in value.path:
            tiles = _udim_tiles(path)
            if not tiles:
                raise TextureUnusable(f"no UDIM tile files match {path}")
        else:
            tiles = [(0, path)]
        space = str(_input_value(node, "sourceColorSpace", "auto"))
        if space not in ("sRGB", "raw", "auto"):
            self.warnings.append(f"{node.GetPath()}.inputs:sourceColorSpace is {space!r}, not sRGB, raw or auto; "
                                 "using auto")
            space = "auto"
        key = (tuple(str(p) for _, p in tiles), space)
        if key not in self._images:
            self._images[key] = _describe(tiles, space)
        return self._images[key]

    def _metadata_wrap(self, image: TextureImage, axis: int) -> str:
        words = _header(Path(image.tiles[0][1]))[4].split(",")
        word = words[min(axis, len(words) - 1)] if words[0] else ""
        return _OIIO_WRAPS.get(word, "repeat")


def _udim_tiles(pattern: Path) -> list[tuple[int, Path]]:
    """The files a ``<UDIM>`` path names: (tile number 1001..1100, file), sorted."""
    head, tail = pattern.name.split(UDIM, 1)
    matcher = re.compile(re.escape(head) + r"(1\d{3})" + re.escape(tail) + "$")
    found = []
    if pattern.parent.is_dir():
        for entry in pattern.parent.iterdir():
            m = matcher.match(entry.name)
            if m and 1001 <= int(m.group(1)) <= 1100:
                found.append((int(m.group(1)), entry))
    return sorted(found)


def _header(path: Path) -> tuple[int, int, int, bool, str, str]:
    """(width, height, channels, 8-bit, wrap metadata, colour-space metadata) of an image file."""
    if not path.is_file():
        raise TextureUnusable(f"texture file {path} not found")
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise TextureUnusable(f"texture file {path} cannot be read ({oiio.geterror().strip() or 'not an image'})")
    try:
        spec = image.spec()
    finally:
        image.close()
    if spec.width < 1 or spec.height < 1:
        raise TextureUnusable(f"texture file {path} has no pixels")
    return (spec.width, spec.height, spec.nchannels, spec.format.basetype == oiio.UINT8,
            spec.get_string_attribute("wrapmodes"), spec.get_string_attribute("oiio:ColorSpace").lower())


def _describe(tiles: list[tuple[int, Path]], space: str) -> TextureImage:
    """Headers checked and contents hashed; ``auto`` resolved as Hydra's image readers do: the
    file's colour-space metadata where it names one, else sRGB for 8-bit RGB(A), raw otherwise."""
    headers = [_header(p) for _, p in tiles]
    width, height, channels, eight_bit, _, colorspace = headers[0]
    if space == "auto":
        if colorspace.startswith(("lin", "raw", "scene")):
            srgb = False
        elif "srgb" in colorspace:
            srgb = True
        else:
            srgb = eight_bit and channels in (3, 4)
    else:
        srgb = space == "sRGB"
    digest = hashlib.sha1(f"srgb={srgb}".encode())
    for number, path in tiles:
        digest.update(f"{number}:".encode())
        digest.update(path.read_bytes())
    return TextureImage(tiles=tuple((n, str(p)) for n, p in tiles), sizes=tuple((h[0], h[1]) for h in headers),
                        srgb=srgb, eight_bit=all(h[3] for h in headers), digest=digest.hexdigest())


def _pick(rgba: tuple[float, ...], channel: str) -> tuple[float, ...]:
    rgba = (rgba + (0.0, 0.0, 0.0, 1.0)[len(rgba):])[:4]
    return rgba[:3] if channel == "rgb" else (rgba["rgba".index(channel)],)


def _four(value: Any) -> tuple[float, float, float, float]:
    v = [float(x) for x in value]
    if not all(math.isfinite(x) for x in v):
        raise SceneError("UsdUVTexture scale or bias holds NaN or inf", hint="author finite values")
    return tuple((v + [0.0, 0.0, 0.0, 1.0][len(v):])[:4])  # type: ignore[return-value]


def _transform2d(node: UsdShade.Shader) -> tuple[tuple[float, float, float], ...]:
    """UsdTransform2d as a 2x3 affine map: scale, then rotate counter-clockwise (degrees), then translate."""
    sx, sy = (float(v) for v in _input_value(node, "scale", (1.0, 1.0)))
    angle = math.radians(float(_input_value(node, "rotation", 0.0)))
    tx, ty = (float(v) for v in _input_value(node, "translation", (0.0, 0.0)))
    c, s = math.cos(angle), math.sin(angle)
    return ((c * sx, -s * sy, tx), (s * sx, c * sy, ty))


def _compose(outer: tuple, inner: tuple) -> tuple[tuple[float, float, float], ...]:
    """outer(inner(st)) of two 2x3 affine maps."""
    a = [[*row] for row in outer]
    b = [[*row] for row in inner]
    return tuple(tuple(a[i][0] * b[0][j] + a[i][1] * b[1][j] + (a[i][2] if j == 2 else 0.0) for j in range(3))
                 for i in range(2))
