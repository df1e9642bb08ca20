"""Previews people look at: tone-mapped frames, contact sheets, animated GIFs and terminal images.

Frames come from a scene (rendered small through ``renderer.render``: reduced resolution and
shadow-map size unless told otherwise) or from an existing EXR sequence. Animated GIFs are written
by OpenImageIO's GIF writer (it writes every subimage as an animation frame); OpenImageIO's WebP
writer holds one image only, so animations are GIF. ``terminal_image`` draws with 24-bit colour
"upper half block" characters, two pixels per character cell, so it works over SSH with no display.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .diff import find_sequence
from ..errors import RenderError, UsageError
from ..frames import frame_label
from ..io.exr import read_exr
from ..progress import progress
from .tonemap import resize, rgb_of, to_display

SCENE_SUFFIXES = (".usda", ".usdc", ".usdz", ".usd", ".json")
PREVIEW_WIDTH = 320
PREVIEW_SHADOW_RESOLUTION = 512
DEFAULT_FPS = 24.0
SHEET_BACKGROUND = 24
SHEET_GAP = 4
LABEL_HEIGHT = 20
HALF_BLOCK = "\u2580"


def is_scene(source: str | Path) -> bool:
    return Path(source).suffix.lower() in SCENE_SUFFIXES


def render_frames(scene_path: str | Path, frames: list[float] | None, everything: bool = False, *,
                  width: int = PREVIEW_WIDTH,
                  height: int | None = None, shadow_resolution: int | None = PREVIEW_SHADOW_RESOLUTION,
                  camera: str | None = None, show_progress: bool = True) -> tuple[dict[float, np.ndarray], float]:
    """Scene-linear RGB frames of a scene (``frames``, else its whole range (``everything``) or its first),
    rendered small (height follows the camera's aperture), and its fps."""
    import renderer

    scene = renderer.load(scene_path, camera=camera)
    if frames is None:
        frames = [float(f) for f in range(int(scene.start), int(scene.end) + 1)] if everything else [float(scene.start)]
    if height is None:
        cam = scene.camera(None)
        aspect = float(cam.vertical_aperture.at(frames[0])) / float(cam.horizontal_aperture.at(frames[0]))
        height = max(1, round(width * aspect))
    result = renderer.render(scene, frames=frames, output=None, width=width, height=height,
                             shadow_resolution=shadow_resolution, show_progress=show_progress)
    return {t: rgb_of(pixels, ("R", "G", "B", "A")) for t, pixels in result.frames.items()}, float(scene.fps)


def read_frames(source: str | Path, frames: list[float] | None, everything: bool,
                show_progress: bool = True) -> tuple[dict[float | None, np.ndarray], float]:
    """Scene-linear RGB frames of an image sequence (``frames``, else all (``everything``) or the first)
    and its frame rate (the files' FramesPerSecond, else 24)."""
    sequence = find_sequence(source)
    if not sequence.files:
        raise UsageError(f"no frames match {source}", file=str(source),
                         hint="give an existing sequence (shot.####.exr, a folder) or a scene file")
    if frames is not None and not sequence.single:
        absent = [frame_label(f) for f in frames if f not in sequence.files]
        if absent:
            have = list(sequence.files)
            raise UsageError(f"frames {', '.join(absent)} are not in the sequence", file=str(source),
                             hint=f"it holds {len(have)} frames, {frame_label(have[0])} to {frame_label(have[-1])}")
        chosen = frames
    else:
        chosen = list(sequence.files) if everything else list(sequence.files)[:1]
    out, fps = {}, DEFAULT_FPS
    with progress("preview", len(chosen), enabled=show_progress) as bar:
        for frame in chosen:
            pixels, spec = read_exr(sequence.files[frame])
            out[frame] = rgb_of(pixels, tuple(spec.channelnames))
            fps = spec.get_float_attribute("FramesPerSecond", fps)
            bar.advance(f"frame {'-' if frame is None else frame_label(frame)}")
    return out, fps


def contact_sheet(frames: dict[float | None, np.ndarray], *, tile_width: int = 256, columns: int | None = None,
                  exposure: float = 0.0, curve: str = "filmic") -> np.ndarray:
    """One uint8 image of all frames in rows of ``columns`` (default: near square), each labelled."""
    columns = columns or math.ceil(math.sqrt(len(frames)))
    tiles = [to_display(resize(rgb, tile_width), exposure, curve) for rgb in frames.values()]
    tile_h, tile_w = tiles[0].shape[:2]
    rows = math.ceil(len(tiles) / columns)
    cell_w, cell_h = tile_w + SHEET_GAP, tile_h + LABEL_HEIGHT + SHEET_GAP
    sheet = np.full((rows * cell_h + SHEET_GAP, columns * cell_w + SHEET_GAP, 3), SHEET_BACKGROUND, np.uint8)
    for i, tile in enumerate(tiles):
        y, x = SHEET_GAP + (i // columns) * cell_h, SHEET_GAP + (i % columns) * cell_w
        sheet[y:y + tile_h, x:x + tile_w] = tile
    buf = oiio.ImageBuf(sheet)
    for i, frame in enumerate(frames):
        y, x = SHEET_GAP + (i // columns) * cell_h + tile_h, SHEET_GAP + (i % columns) * cell_w
        cell = oiio.ROI(x, x + tile_w, y, y + LABEL_HEIGHT, 0, 1, 0, 3)   # labels never spill into neighbours
        oiio.ImageBufAlgo.render_text(buf, x + 2, y + LABEL_HEIGHT - 5, "-" if frame is None else frame_label(frame),
                                      LABEL_HEIGHT - 6, "", (0.9, 0.9, 0.9), roi=cell)
    return np.asarray(buf.get_pixels(oiio.UINT8)).reshape(sheet.shape)


def write_animation(path: str | Path, images: list[np.ndarray], fps: float) -> None:
    """An animated GIF of uint8 images (all the same size) at ``fps``, looping forever."""
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise UsageError(f"cannot animate {path.suffix or 'files without a suffix'}", file=str(path),
                         hint="write .gif (OpenImageIO's WebP writer holds a single image)")
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = images[0].shape[:2]
    spec = oiio.ImageSpec(w, h, 3, oiio.UINT8)
    spec.attribute("FramesPerSecond", oiio.TypeRational, (round(fps * 1000), 1000))
    spec.attribute("oiio:LoopCount", 0)
    out = oiio.ImageOutput.create(str(path))
    ok = out is not None and out.open(str(path), [spec] * len(images))
    for i, image in enumerate(images):
        ok = ok and (i == 0 or out.open(str(path), spec, "AppendSubimage"))
        ok = ok and out.write_image(np.ascontiguousarray(image[..., :3]))
    if out is None or not (ok and out.close()):
        raise RenderError(f"cannot write animation: {oiio.geterror() or (out and out.geterror())}",
                          file=str(path), hint="check that the folder is writable")


def terminal_size(width: int, height: int, columns: int) -> tuple[int, int]:
    """(columns, pixel rows) for an image drawn ``columns`` characters wide: square pixels, even rows."""
    columns = max(1, min(columns, width))
    rows = max(2, round(height * columns / width))
    return columns, rows + rows % 2


def terminal_image(rgb: np.ndarray, columns: int, exposure: float = 0.0, curve: str = "filmic") -> str:
    """Scene-linear RGB as lines of half blocks ``columns`` characters wide."""
    cols, rows = terminal_size(rgb.shape[1], rgb.shape[0], columns)
    return _half_blocks(to_display(resize(rgb, cols, rows), exposure, curve))


def terminal_display(image: np.ndarray, columns: int) -> str:
    """An already tone-mapped uint8 image (a contact sheet) as lines of half blocks."""
    cols, rows = terminal_size(image.shape[1], image.shape[0], columns)
    small = resize(image[..., :3].astype(np.float32), cols, rows)
    return _half_blocks(np.clip(np.round(small), 0, 255).astype(np.uint8))


def _half_blocks(image: np.ndarray) -> str:
    """Foreground colour the upper pixel, background the lower one, reset at each line's end."""
    lines = []
    for y in range(0, image.shape[0], 2):
        cells = [f"\x1b[38;2;{t[0]};{t[1]};{t[2]}m\x1b[48;2;{b[0]};{b[1]};{b[2]}m{HALF_BLOCK}"
                 for t, b in zip(image[y], image[y + 1])]
        lines.append("".join(cells) + "\x1b[0m")
    return "\n".join(lines) + "\n"
