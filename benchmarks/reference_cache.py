"""The exact reference of a scene file's frame at 4x4 rays a pixel, box-filtered, kept on disk
between benchmark runs: at 1280x720 it takes over 20 minutes here, and msaa_bench.py,
cascades_bench.py and quality_sweeps.py measure the demo against the same one.

The cache key is the scene file's bytes, the source of every renderer module the loader and the
reference import (both decide what the reference sees; the GL renderer, the plan and the tools do
not, so changing them keeps the cache), the frame, the size and the ray count, so any change to
what the reference sees is a new key. Files go to benchmarks/out/reference-cache/ (git-ignored).
"""
from __future__ import annotations

import hashlib
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / "out" / "reference-cache"
SAMPLES = 4  # rays per pixel side


@dataclass
class PixelAreaReference:
    beauty: np.ndarray                 # (h, w, 4) float64, the mean of the pixel's rays
    visibility: dict[str, np.ndarray]  # per shadowed light, (h, w) float64
    edges: np.ndarray                  # (h, w) bool: the pixel's rays do not all hit one instance (a miss is one more)


# Lists the renderer modules the loader and the reference import, from a fresh interpreter: in
# this one a benchmark has imported the GL renderer too.
_IMPORTED = ("import sys, renderer.io.usd, renderer.reference.shade; "
             "print('\\n'.join(m.__file__ for n, m in sys.modules.items() "
             "if n.split('.')[0] == 'renderer' and getattr(m, '__file__', None)))")


def reference_sources() -> list[Path]:
    """The source files of the renderer modules the loader and the reference import."""
    out = subprocess.run([sys.executable, "-c", _IMPORTED], cwd=ROOT, check=True, capture_output=True, text=True)
    return sorted({Path(line) for line in out.stdout.splitlines() if line})


def _key(scene_file: Path, t: float, width: int, height: int) -> str:
    digest = hashlib.sha256(scene_file.read_bytes())
    for source in reference_sources():
        digest.update(source.relative_to(ROOT).as_posix().encode() + source.read_bytes())
    digest.update(f"{t!r} {width} {height} {SAMPLES}".encode())
    return digest.hexdigest()[:24]


def pixel_area_reference(scene_file: Path, t: float, width: int, height: int) -> PixelAreaReference:
    """The reference of frame ``t`` at ``width`` x ``height``, from the cache or computed (and kept)."""
    path = CACHE / f"{scene_file.stem}-{width}x{height}-{t:g}-{_key(scene_file, t, width, height)}.npz"
    if path.exists():
        data = np.load(path)
        visibility = {k[len("visibility:"):]: data[k] for k in data.files if k.startswith("visibility:")}
        return PixelAreaReference(data["beauty"], visibility, data["edges"])
    from renderer.io.usd import load_usd
    from renderer.reference.shade import render

    k = SAMPLES
    ref = render(load_usd(scene_file), t, width * k, height * k, None)

    def down(a: np.ndarray) -> np.ndarray:
        return a.astype(np.float64).reshape((height, k, width, k) + a.shape[2:]).mean(axis=(1, 3))

    ids = np.full(width * k * height * k, -1, dtype=np.int64)
    ids[ref.hits.pixels] = ref.hits.instance
    ids = ids.reshape(height, k, width, k)
    out = PixelAreaReference(down(ref.beauty), {name: down(v) for name, v in ref.visibility.items()},
                             ids.max(axis=(1, 3)) != ids.min(axis=(1, 3)))
    CACHE.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial.npz")
    np.savez(partial, beauty=out.beauty, edges=out.edges, **{f"visibility:{n}": v for n, v in out.visibility.items()})
    partial.replace(path)  # never a half-written cache file
    return out
