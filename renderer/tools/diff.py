"""Diff two rendered sequences frame by frame, in OpenImageIO ``idiff``'s terms.

Each side is a ``####`` / ``%04d`` pattern, a folder holding one sequence, or a single image.
Frames are matched by number. Per frame we measure what ``idiff`` prints (mean and max abs error,
RMSE, PSNR with idiff's peak, pixels over the warn/fail thresholds) plus per-channel values,
relative MSE and mean HDR-FLIP, and classify with idiff's thresholds and exit codes:
0 ok, 1 warn, 2 fail, 3 size (resolution or channels) mismatch, 4 missing or unreadable frames.
NaN and inf are counted per side and channel; a non-finite value the other side does not share
fails the frame, a shared one warns, so neither ever passes silently.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
from ..errors import RenderError, UsageError
from ..frames import frame_label, pattern_regex
from ..io.exr import read_exr
from ..progress import progress

OK, WARN, FAIL, SIZE, MISSING = 0, 1, 2, 3, 4
STATUS = {OK: "ok", WARN: "warn", FAIL: "fail", SIZE: "size", MISSING: "missing"}

IMAGE_SUFFIXES = (".exr", ".tif", ".tiff", ".png", ".hdr")
_FOLDER_FRAME = re.compile(r"^(.*?)(\d+)(\.[A-Za-z0-9]+)$")
_PATTERN = re.compile(r"#+|%0?\d*d")
REL_MSE_EPSILON = 0.01          # relMSE = mean((test - ref)^2 / (ref^2 + eps)), as in Rousselle et al.
_IGNORED_METADATA = {"DateTime"}  # changes with every write, tells nothing about the render


# ----------------------------------------------------------------------------- finding frames

@dataclass(frozen=True)
class Sequence:
    """Frame number -> file for one side; a single image has the one key ``None``."""

    source: str
    files: dict[float | None, Path]

    @property
    def single(self) -> bool:
        return list(self.files) == [None]


def find_sequence(source: str | Path) -> Sequence:
    """Resolve a pattern, a folder or a single image to its files (missing files stay listed)."""
    text = str(source)
    path = Path(text)
    if _PATTERN.search(path.name):
        regex = pattern_regex(text)
        folder = path.parent
        files = {}
        if folder.is_dir():
            for entry in folder.iterdir():
                m = regex.match(entry.name)
                if m:
                    files[float(m.group(1))] = entry
        return Sequence(text, dict(sorted(files.items())))
    if path.is_dir():
        return _folder_sequence(path)
    return Sequence(text, {None: path})


def _folder_sequence(folder: Path) -> Sequence:
    groups: dict[tuple[str, str], dict[float | None, Path]] = {}
    for entry in folder.iterdir():
        m = _FOLDER_FRAME.match(entry.name)
        if m and m.group(3).lower() in IMAGE_SUFFIXES and not entry.name.startswith("."):
            groups.setdefault((m.group(1), m.group(3)), {})[float(m.group(2))] = entry
    if len(groups) > 1:
        names = [f"{prefix}####{suffix}" for prefix, suffix in sorted(groups)]
        raise UsageError(f"folder holds several sequences: {', '.join(names)}", file=str(folder),
                         hint=f"name one with a pattern, e.g. {folder / names[0]}")
    files = next(iter(groups.values()), {})
    return Sequence(str(folder), dict(sorted(files.items())))


def match_frames(ref: Sequence, test: Sequence) -> list[tuple[float | None, Path | None, Path | None]]:
    """Pairs (frame, ref file, test file) by frame number; a side lacking a frame gives ``None``.

    A single image against a folder is compared with the folder's file of the same name, as idiff does.
    """
    if ref.single and Path(test.source).is_dir():
        return [(None, ref.files[None], Path(test.source) / ref.files[None].name)]
    if test.single and Path(ref.source).is_dir():
        return [(None, Path(ref.source) / test.files[None].name, test.files[None])]
    if ref.single != test.single:
        raise UsageError(f"cannot compare a single image with a sequence ({ref.source} vs {test.source})",
                         hint="give two sequences, two images, or an image and a folder")
    frames = sorted(set(ref.files) | set(test.files), key=lambda f: -math.inf if f is None else f)
    return [(f, ref.files.get(f), test.files.get(f)) for f in frames]


# ----------------------------------------------------------------------------- reading

@dataclass
class Image:
    """Float pixels (H x W x C), channel names and metadata of one file."""

    pixels: np.ndarray
    channels: tuple[str, ...]
    metadata: dict[str, Any]
    origin: tuple[int, int]
    format: str


def read_image(path: Path) -> Image | str:
    """The image at ``path``, or the reason it cannot be read (a missing file included)."""
    if not path.is_file():
        return f"{path}: no such file"
    try:
        pixels, spec = read_exr(path)
    except RenderError as err:
        return str(err)
    return Image(pixels.astype(np.float32, copy=False), tuple(spec.channelnames),
                 {a.name: a.value for a in spec.extra_attribs}, (spec.x, spec.y), str(spec.format))


# ----------------------------------------------------------------------------- measuring

@dataclass(frozen=True)
class Thresholds:
    """idiff's thresholds: a value fails when its abs error is over ``fail`` and its error relative to
    the mean of |ref| and |test| is over ``fail_relative``; a frame fails when more than
    ``fail_percent`` % of its pixels fail or any error is over ``hard_fail`` (likewise warn)."""

    fail: float = 1e-6
    fail_percent: float = 0.0
    hard_fail: float = math.inf
    fail_relative: float = 0.0
    warn: float = 1e-6
    warn_percent: float = 0.0
    hard_warn: float = math.inf
    warn_relative: float = 0.0


@dataclass
class ChannelStats:
    name: str
    max_error: float
    max_pixel: tuple[int, int]
    mean_error: float
    rmse: float
    psnr: float
    rel_mse: float
    fail_share: float
    nan: tuple[int, int]       # (ref, test)
    inf: tuple[int, int]


@dataclass
class MetadataDiff:
    key: str
    ref: Any
    test: Any


@dataclass
class FrameDiff:
    """Everything measured for one frame; ``code`` is its idiff exit code."""

    frame: float | None
    ref: str | None
    test: str | None
    code: int = OK
    problems: list[str] = field(default_factory=list)
    width: int = 0
    height: int = 0
    channels: tuple[str, ...] = ()
    max_error: float = 0.0
    max_pixel: tuple[int, int, str] = (0, 0, "")
    mean_error: float = 0.0
    rmse: float = 0.0
    psnr: float = math.inf
    rel_mse: float = 0.0
    fail_pixels: int = 0
    warn_pixels: int = 0
    fail_share: float = 0.0
    nonfinite_mismatch: int = 0
    nonfinite_shared: int = 0
    flip: float | None = None
    per_channel: list[ChannelStats] = field(default_factory=list)
    metadata: list[MetadataDiff] = field(default_factory=list)

    @property
    def label(self) -> str:
        return "image" if self.frame is None else frame_label(self.frame)

    @property
    def status(self) -> str:
        return STATUS[self.code]


@dataclass
class FramePixels:
    """The compared pixels of one frame, handed to report writers (common channels only)."""

    ref: np.ndarray
    test: np.ndarray
    channels: tuple[str, ...]
    flip_map: np.ndarray | None


@dataclass
class SequenceDiff:
    ref: str
    test: str
    thresholds: Thresholds
    frames: list[FrameDiff]

    @property
    def code(self) -> int:
        """The exit code: the worst frame's (no frames at all counts as missing)."""
        return max((f.code for f in self.frames), default=MISSING)

    def worst_first(self) -> list[FrameDiff]:
        return sorted(self.frames, key=lambda f: (f.code, f.fail_share, f.rmse), reverse=True)

    def to_json(self) -> str:
        """JSON for pipelines; infinite numbers (PSNR of identical frames, unset hard limits) are null."""
        data = {"ref": self.ref, "test": self.test, "code": self.code, "status": STATUS[self.code],
                "thresholds": asdict(self.thresholds),
                "frames": [dict(asdict(f), status=f.status) for f in self.frames]}
        return json.dumps(_finite(data), indent=2)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def compare_images(ref: Image, test: Image, thresholds: Thresholds, frame: FrameDiff,
                   flip: bool = True) -> FramePixels | None:
    """Fill ``frame`` with the measurements of ``test`` against ``ref``; pixels for reports, or None."""
    frame.height, frame.width = ref.pixels.shape[:2]
    frame.metadata = metadata_differences(ref, test)
    if ref.pixels.shape[:2] != test.pixels.shape[:2]:
        frame.code = SIZE
        frame.problems.append(f"resolution {ref.pixels.shape[1]}x{ref.pixels.shape[0]} vs "
                              f"{test.pixels.shape[1]}x{test.pixels.shape[0]}")
        return None
    common = tuple(c for c in ref.channels if c in test.channels)
    if common != ref.channels or len(test.channels) != len(ref.channels):
        frame.code = SIZE
        frame.problems.append(f"channels {','.join(ref.channels)} vs {','.join(test.channels)}")
        if not common:
            return None
    a = ref.pixels[..., [ref.channels.index(c) for c in common]]
    b = test.pixels[..., [test.channels.index(c) for c in common]]
    frame.channels = common
    _measure(a, b, common, ref.origin, thresholds, frame)
    flip_map = None
    if flip:
        frame.flip, flip_map = _flip(a, b, common)
    frame.code = max(frame.code, _verdict(frame, thresholds))
    return FramePixels(a, b, common, flip_map)


def _measure(a: np.ndarray, b: np.ndarray, channels: tuple[str, ...], origin: tuple[int, int],
             t: Thresholds, frame: FrameDiff) -> None:
    finite = np.isfinite(a) & np.isfinite(b)
    shared = (np.isnan(a) & np.isnan(b)) | (np.isinf(a) & (a == b))
    mismatch = ~finite & ~shared
    d = np.where(finite, np.abs(a.astype(np.float64) - b), 0.0)
    meanabs = np.where(finite, 0.5 * (np.abs(a) + np.abs(b)), 0.0)
    rel = np.divide(d, meanabs, out=np.zeros_like(d), where=meanabs > 0)
    failing = (d > t.fail) & (rel > t.fail_relative)
    warning = (d > t.warn) & (rel > t.warn_relative)
    peak = np.where(finite, np.maximum(np.abs(a), np.abs(b)), 0.0)
    npix = a.shape[0] * a.shape[1]
    n = max(int(finite.sum()), 1)

    frame.nonfinite_mismatch = int(mismatch.any(axis=2).sum())
    frame.nonfinite_shared = int(shared.any(axis=2).sum())
    frame.fail_pixels = int((failing | mismatch).any(axis=2).sum())
    frame.warn_pixels = int((warning | mismatch).any(axis=2).sum())
    frame.fail_share = frame.fail_pixels / max(npix, 1)
    flat = int(np.argmax(d))                       # first maximum in y, x, channel order, as idiff
    y, x, c = np.unravel_index(flat, d.shape)
    frame.max_error = float(d.flat[flat])
    frame.max_pixel = (int(x) + origin[0], int(y) + origin[1], channels[c])
    frame.mean_error = float(d.sum() / n)
    frame.rmse = float(math.sqrt((d * d).sum() / n))
    frame.psnr = _psnr(max(1.0, float(peak.max(initial=0.0))), frame.rmse)
    ref_sq = np.where(finite, a.astype(np.float64) ** 2, 0.0)
    frame.rel_mse = float((d * d / (ref_sq + REL_MSE_EPSILON)).sum() / n)

    for i, name in enumerate(channels):
        di, fi = d[..., i], finite[..., i]
        ni = max(int(fi.sum()), 1)
        yi, xi = np.unravel_index(int(np.argmax(di)), di.shape)
        rmse = math.sqrt(float((di * di).sum()) / ni)
        frame.per_channel.append(ChannelStats(
            name=name, max_error=float(di.max(initial=0.0)), max_pixel=(int(xi) + origin[0], int(yi) + origin[1]),
            mean_error=float(di.sum() / ni), rmse=rmse,
            psnr=_psnr(max(1.0, float(peak[..., i].max(initial=0.0))), rmse),
            rel_mse=float((di * di / (ref_sq[..., i] + REL_MSE_EPSILON)).sum() / ni),
            fail_share=float((failing[..., i] | mismatch[..., i]).sum() / max(npix, 1)),
            nan=(int(np.isnan(a[..., i]).sum()), int(np.isnan(b[..., i]).sum())),
            inf=(int(np.isinf(a[..., i]).sum()), int(np.isinf(b[..., i]).sum()))))
    if frame.nonfinite_mismatch:
        frame.problems.append(f"{frame.nonfinite_mismatch} pixels with NaN/inf on one side only")
    if frame.nonfinite_shared:
        frame.problems.append(f"{frame.nonfinite_shared} pixels with the same NaN/inf on both sides")


def _psnr(peak: float, rmse: float) -> float:
    return math.inf if rmse == 0 else 20.0 * math.log10(peak / rmse)


def _verdict(frame: FrameDiff, t: Thresholds) -> int:
    """idiff's rule, except that the warn test is made even when no pixel fails (idiff 3.x skips it)."""
    npix = frame.width * frame.height or 1
    if frame.nonfinite_mismatch or frame.fail_pixels > t.fail_percent / 100.0 * npix or frame.max_error > t.hard_fail:
        return FAIL
    if frame.nonfinite_shared or frame.warn_pixels > t.warn_percent / 100.0 * npix or frame.max_error > t.hard_warn:
        return WARN
    return OK


def _flip(a: np.ndarray, b: np.ndarray, channels: tuple[str, ...]) -> tuple[float | None, np.ndarray | None]:
    """Mean HDR-FLIP and its error map on R, G, B (negative and non-finite values taken as 0)."""
    if not all(c in channels for c in "RGB"):
        return None, None
    idx = [channels.index(c) for c in "RGB"]
    ref = np.nan_to_num(a[..., idx], nan=0.0, posinf=0.0, neginf=0.0).clip(0.0, None)
    test = np.nan_to_num(b[..., idx], nan=0.0, posinf=0.0, neginf=0.0).clip(0.0, None)
    luminance = ref @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    if float(luminance.max(initial=0.0)) <= 1e-30:
        # HDR-FLIP derives its exposures from the reference's peak; a black reference has none
        # (flip_evaluator aborts the process on it), so FLIP is undefined here.
        return None, None
    import flip_evaluator

    error_map, mean, _ = flip_evaluator.evaluate(np.ascontiguousarray(ref, dtype=np.float32),
                                                 np.ascontiguousarray(test, dtype=np.float32),
                                                 "HDR", applyMagma=False)
    return float(mean), np.asarray(error_map).reshape(ref.shape[:2])


def metadata_differences(ref: Image, test: Image) -> list[MetadataDiff]:
    """Differences in format, channels and metadata (camera matrices, settings JSON key by key)."""
    out = []
    if ref.format != test.format:
        out.append(MetadataDiff("format", ref.format, test.format))
    if ref.channels != test.channels:
        out.append(MetadataDiff("channels", ",".join(ref.channels), ",".join(test.channels)))
    for key in sorted((set(ref.metadata) | set(test.metadata)) - _IGNORED_METADATA):
        out.extend(_value_differences(key, ref.metadata.get(key), test.metadata.get(key)))
    return out


def _value_differences(key: str, a: Any, b: Any) -> list[MetadataDiff]:
    if isinstance(a, str) and isinstance(b, str):
        ja, jb = _json_object(a), _json_object(b)
        if ja is not None and jb is not None:
            return [d for k in sorted(set(ja) | set(jb)) for d in _value_differences(f"{key}.{k}", ja.get(k), jb.get(k))]
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in _value_differences(f"{key}.{k}", a.get(k), b.get(k))]
    if _numeric(a) and _numeric(b):
        na, nb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        same = na.shape == nb.shape and np.allclose(na, nb, rtol=1e-6, atol=1e-9, equal_nan=True)
    else:
        same = a == b
    return [] if same else [MetadataDiff(key, _plain(a), _plain(b))]


def _json_object(text: str) -> dict | None:
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def _numeric(value: Any) -> bool:
    try:
        return value is not None and not isinstance(value, str) and np.asarray(value).dtype.kind in "biuf"
    except (TypeError, ValueError):
        return False


def _plain(value: Any) -> Any:
    return np.asarray(value).tolist() if isinstance(value, np.ndarray) else value


# ----------------------------------------------------------------------------- the sequence

FrameSink = Callable[[FrameDiff, FramePixels | None], None]


def diff_sequences(ref: str | Path, test: str | Path, thresholds: Thresholds = Thresholds(), *,
                   flip: bool = True, on_frame: FrameSink | None = None,
                   show_progress: bool = True) -> SequenceDiff:
    """Compare every frame of ``test`` with the same frame of ``ref``; ``on_frame`` sees each one."""
    pairs = match_frames(find_sequence(ref), find_sequence(test))
    frames = []
    with progress("diff", len(pairs), enabled=show_progress) as bar:
        for number, ref_path, test_path in pairs:
            frames.append(_diff_frame(number, ref_path, test_path, thresholds, flip, on_frame))
            bar.advance(f"frame {frames[-1].label} {frames[-1].status}")
    return SequenceDiff(str(ref), str(test), thresholds, frames)


def _diff_frame(number: float | None, ref_path: Path | None, test_path: Path | None, thresholds: Thresholds,
                flip: bool, on_frame: FrameSink | None) -> FrameDiff:
    frame = FrameDiff(number, _text(ref_path), _text(test_path))
    images = []
    for side, path in (("ref", ref_path), ("test", test_path)):
        image = read_image(path) if path is not None else f"no {side} frame"
        if isinstance(image, str):
            frame.code = MISSING
            frame.problems.append(image)
        images.append(image)
    pixels = None
    if frame.code != MISSING:
        pixels = compare_images(images[0], images[1], thresholds, frame, flip)
    if on_frame is not None:
        on_frame(frame, pixels)
    return frame


def _text(path: Path | None) -> str | None:
    return None if path is None else str(path)


def metadata_summary(frames: Iterable[FrameDiff]) -> list[tuple[MetadataDiff, int]]:
    """Each differing metadata key once, with its first values and how many frames differ in it."""
    seen: dict[str, list] = {}
    for frame in frames:
        for d in frame.metadata:
            entry = seen.setdefault(d.key, [d, 0])
            entry[1] += 1
    return [(d, n) for d, n in seen.values()]
