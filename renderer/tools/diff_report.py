"""The ``luces diff --report DIR`` page: what a person looks at when a regression run fails.

DIR/index.html holds the verdict, a plot of error per frame across the sequence, the metadata that
differs, and per frame (worst first) thumbnails of ref, test, a false-colour difference and the
HDR-FLIP map. Images sit next to the page (DIR/img/*.png, referenced relatively), so the folder is
self-contained; the signed differences ``test - ref`` are written as float EXRs to DIR/exr/.
A small script on the page counts the images that loaded and any script errors (``data-images``,
``data-errors`` on <body>), so a headless browser can check the page.
"""
from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .diff import STATUS, FrameDiff, FramePixels, SequenceDiff, metadata_summary
from ..errors import RenderError
from .tonemap import resize, rgb_of, to_display, write_png

THUMB_WIDTH = 256
_COLOURS = {"ok": "#2e7d32", "warn": "#b58900", "fail": "#c62828", "size": "#8e24aa", "missing": "#8e24aa"}


class Report:
    """Collects frames while the diff runs (``add``), then writes the page (``finish``)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        (self.folder / "img").mkdir(parents=True, exist_ok=True)
        (self.folder / "exr").mkdir(parents=True, exist_ok=True)
        self.images: dict[str, dict[str, str]] = {}
        self.scales: dict[str, float] = {}

    def add(self, frame: FrameDiff, pixels: FramePixels | None) -> None:
        """Thumbnails and the difference EXR of one frame (nothing to show when it could not be compared)."""
        if pixels is None:
            return
        name = frame.label
        ref, test = rgb_of(pixels.ref, pixels.channels), rgb_of(pixels.test, pixels.channels)
        width = min(THUMB_WIDTH, ref.shape[1])
        thumbs = {"ref": to_display(resize(ref, width)), "test": to_display(resize(test, width))}
        error = np.nan_to_num(np.abs(test.astype(np.float64) - ref), nan=np.inf).max(axis=-1)
        finite = error[np.isfinite(error)]
        scale = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
        thumbs["diff"] = _false_colour(error / scale, "inferno", width)
        if pixels.flip_map is not None:
            thumbs["flip"] = _false_colour(pixels.flip_map, "magma", width)
        files = {}
        for kind, image in thumbs.items():
            write_png(self.folder / "img" / f"{kind}.{name}.png", image)
            files[kind] = f"img/{kind}.{name}.png"
        exr = self.folder / "exr" / f"diff.{name}.exr"
        _write_exr(exr, pixels.test.astype(np.float32) - pixels.ref, pixels.channels)
        files["exr"] = f"exr/{exr.name}"
        self.images[frame.label], self.scales[frame.label] = files, scale

    def finish(self, result: SequenceDiff) -> Path:
        """Write the plot and index.html; returns the page's path."""
        if any(f.channels for f in result.frames):
            _plot(result, self.folder / "img" / "errors.png")
        page = self.folder / "index.html"
        page.write_text(self._html(result), encoding="utf-8")
        return page

    def _html(self, result: SequenceDiff) -> str:
        e = html.escape
        t = result.thresholds
        counts = ", ".join(f"{sum(f.status == s for f in result.frames)} {s}" for s in STATUS.values()
                           if any(f.status == s for f in result.frames))
        status = STATUS[result.code]
        parts = [f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>luces diff: {e(result.test)} vs {e(result.ref)}</title>
<style>
body {{ font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; background: #fafafa; color: #222; }}
h1 {{ font-size: 1.3em; }} .verdict {{ color: #fff; padding: 0.1em 0.5em; border-radius: 3px; }}
table {{ border-collapse: collapse; }} td, th {{ padding: 0.2em 0.6em; border-bottom: 1px solid #ddd; text-align: left; }}
.frame {{ background: #fff; border: 1px solid #ddd; margin: 1em 0; padding: 0.6em; }}
.thumbs {{ display: flex; gap: 0.6em; flex-wrap: wrap; }} figure {{ margin: 0; }}
figcaption {{ font-size: 12px; color: #555; }} img {{ image-rendering: pixelated; display: block; }}
.thumbs img {{ width: {THUMB_WIDTH}px; height: auto; }}
</style></head>
<body data-images="" data-errors="0">
<h1>luces diff <span class="verdict" style="background:{_COLOURS[status]}">{status.upper()}</span>
(exit code {result.code})</h1>
<p>ref: <code>{e(result.ref)}</code><br>test: <code>{e(result.test)}</code><br>
{len(result.frames)} frames: {e(counts or 'none found')}<br>
thresholds: fail {t.fail:g} (relative {t.fail_relative:g}, {t.fail_percent:g} % allowed, hard {t.hard_fail:g}),
warn {t.warn:g} (relative {t.warn_relative:g}, {t.warn_percent:g} % allowed, hard {t.hard_warn:g})</p>
"""]
        if (self.folder / "img" / "errors.png").exists():
            parts.append('<h2>Error per frame</h2>\n<img src="img/errors.png" alt="error per frame">\n')
        meta = metadata_summary(result.frames)
        if meta:
            parts.append("<h2>Metadata differences</h2>\n<table><tr><th>key</th><th>ref</th><th>test</th>"
                         "<th>frames</th></tr>\n")
            parts += [f"<tr><td>{e(d.key)}</td><td>{e(repr(d.ref))}</td><td>{e(repr(d.test))}</td><td>{n}</td></tr>\n"
                      for d, n in meta]
            parts.append("</table>\n")
        parts.append("<h2>Frames, worst first</h2>\n")
        for f in result.worst_first():
            parts.append(self._frame_html(f))
        parts.append("""<script>
window.addEventListener("error", () => { document.body.dataset.errors = Number(document.body.dataset.errors) + 1; }, true);
window.addEventListener("load", () => {
  const imgs = Array.from(document.images);
  const ok = imgs.filter(i => i.complete && i.naturalWidth > 0).length;
  document.body.dataset.images = ok + "/" + imgs.length;
  document.getElementById("loaded").textContent = ok + " of " + imgs.length + " images loaded";
});
</script>
<p id="loaded"></p>
</body></html>
""")
        return "".join(parts)

    def _frame_html(self, f: FrameDiff) -> str:
        e = html.escape
        colour = _COLOURS[f.status]
        stats = (f"max {_num(f.max_error)} at ({f.max_pixel[0]}, {f.max_pixel[1]}, {e(f.max_pixel[2])}), "
                 f"mean {_num(f.mean_error)}, RMSE {_num(f.rmse)}, PSNR {_num(f.psnr)} dB, relMSE {_num(f.rel_mse)}, "
                 f"{f.fail_pixels} pixels ({100 * f.fail_share:.3g} %) fail, FLIP {_num(f.flip)}"
                 if f.channels else "not compared")
        out = [f'<div class="frame" id="frame-{e(f.label)}"><b>frame {e(f.label)}</b> '
               f'<span class="verdict" style="background:{colour}">{f.status}</span> {stats}']
        if f.problems:
            out.append("<br>" + e("; ".join(f.problems)))
        files = self.images.get(f.label)
        if files:
            captions = {"ref": "ref", "test": "test",
                        "diff": f"|test - ref|, max over RGB, 0 to {self.scales[f.label]:.3g}",
                        "flip": "HDR-FLIP, 0 to 1"}
            out.append('<div class="thumbs">')
            out += [f'<figure><img src="{files[k]}" alt="{k} frame {e(f.label)}"><figcaption>{e(c)}</figcaption></figure>'
                    for k, c in captions.items() if k in files]
            out.append(f'</div><a href="{files["exr"]}">difference EXR</a>')
        out.append("</div>\n")
        return "".join(out)


def _num(value: float | None) -> str:
    if value is None:
        return "-"
    return "inf" if math.isinf(value) else f"{value:.4g}"


def _false_colour(values: np.ndarray, cmap: str, width: int) -> np.ndarray:
    """Values in [0, 1] through a matplotlib colour map; non-finite ones white."""
    small = resize(np.nan_to_num(values, nan=0.0, posinf=1.0)[..., None].astype(np.float32), width)[..., 0]
    rgb = (colormaps[cmap](np.clip(small, 0.0, 1.0))[..., :3] * 255.0).round().astype(np.uint8)
    bad = resize((~np.isfinite(values))[..., None].astype(np.float32), width)[..., 0] > 0
    rgb[bad] = 255
    return rgb


def _write_exr(path: Path, pixels: np.ndarray, channels: tuple[str, ...]) -> None:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], oiio.FLOAT)
    spec.channelnames = channels
    spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(path))
    if out is None or not (out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels)) and out.close()):
        raise RenderError(f"cannot write difference image: {oiio.geterror()}", file=str(path),
                          hint="check that the report folder is writable")


def _plot(result: SequenceDiff, path: Path) -> None:
    """Max, RMSE and mean error per frame (log scale) with the fail threshold, FLIP on the right axis."""
    frames = [f for f in result.frames if f.channels]
    x = [0.0 if f.frame is None else f.frame for f in frames]
    fig = Figure(figsize=(10, 3.2), dpi=100, layout="constrained")
    ax = fig.add_subplot()
    floor = 1e-9  # zero error has no place on a log axis; drawn at the floor
    for name, values, style in (("max", [f.max_error for f in frames], "-o"),
                                ("RMSE", [f.rmse for f in frames], "-s"),
                                ("mean", [f.mean_error for f in frames], "-^")):
        ax.plot(x, np.maximum(values, floor), style, markersize=3, label=f"{name} abs error")
    ax.axhline(max(result.thresholds.fail, floor), color="#c62828", linestyle="--", linewidth=1, label="--fail")
    bad = [(xi, max(f.max_error, floor)) for xi, f in zip(x, frames) if f.code >= 2]
    if bad:
        ax.plot(*zip(*bad), "x", color="#c62828", markersize=8, label="failed frame")
    ax.set_yscale("log")
    ax.set_xlabel("frame")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("abs error")
    handles, labels = ax.get_legend_handles_labels()
    flips = [(xi, f.flip) for xi, f in zip(x, frames) if f.flip is not None]
    if flips:
        ax2 = ax.twinx()
        handles += ax2.plot(*zip(*flips), ":", color="#6a1b9a")
        labels.append("mean HDR-FLIP (right)")
        ax2.set_ylabel("mean HDR-FLIP")
        ax2.set_ylim(bottom=0.0)
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)
    fig.savefig(path)
