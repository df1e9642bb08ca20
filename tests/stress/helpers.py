"""What every stress case checks, in one place: render a scene file of scenes/stress/ with the shadow
AOV, compare it with the exact reference, bound its energy by a closed form, write it twice as EXRs
and compare the bytes, and record the numbers (pytest's ``record_property``) that
tests/stress/report.py turns into the stress table of docs/ACCURACY.md.
"""
from __future__ import annotations

import gc
import math
import re
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

import moderngl
import numpy as np
from pxr import Sdf

import renderer
from renderer.io.exr import read_exr
from renderer.io.usd import load_usd
from renderer.reference import render as reference
from renderer.reference import surface_terms
from renderer.frame_loop import Renderer, RenderSettings, render_sequence
from renderer.scene import DISTANT, DOME, Scene
from renderer.scene.frame import frame_state
from renderer.shadows.frusta import world_box

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes" / "stress"
sys.path.insert(0, str(ROOT))  # the shadow metric lives with the benchmark that reports it
sys.path.insert(0, str(SCENES))  # and the cases' constants with their generator, make_stress.py
from benchmarks.shadow_quality import edge_band, relative_rmse, visibility_mismatch  # noqa: E402

SIZE = 64
MISMATCH_LIMIT = 0.005  # shadow AOV vs reference: at most 0.5 % of compared pixels (tests/test_shadows.py's)
Record = Callable[[str, Any], None]  # pytest's record_property


def scene_file(name: str) -> Path:
    return SCENES / f"{name}.usda"


@lru_cache(maxsize=None)
def load_case(name: str) -> Scene:
    """The case's Scene (plain data, never changed by rendering, so loaded once per session)."""
    return load_usd(scene_file(name))


def expectation(name: str) -> str:
    """The case's stated expectation: the layer doc its generator wrote."""
    return Sdf.Layer.FindOrOpen(str(scene_file(name))).documentation


def frames_of(scene: Scene) -> list[float]:
    return [float(t) for t in range(int(scene.start), int(scene.end) + 1)]


def record(record_property: Record, **numbers: Any) -> None:
    """Numbers for the stress table (recorded before the asserts, so failures report them too)."""
    for key, value in numbers.items():
        record_property(key, float(value) if isinstance(value, (float, np.floating, np.integer)) else value)


def render_frames(scene: Scene, ctx: moderngl.Context, frames: list[float], size: int = SIZE,
                  **settings: Any) -> tuple[Renderer, dict[float, np.ndarray]]:
    """Render ``frames`` in order with the shadow AOV: (renderer, {t: (H, W, 4 + lights) float32})."""
    r = Renderer(scene, RenderSettings(width=size, height=size, aovs=("shadow",), **settings), ctx=ctx,
                 frames=frames)
    try:
        return r, {t: r.frame(t) for t in frames}
    finally:
        r.release()


def aov(r: Renderer, pixels: np.ndarray, path: str) -> np.ndarray:
    """The shadow AOV channel of the light at ``path``."""
    return pixels[..., 4 + [s.path for s in r.plan.shadowed].index(path)]


def nonfinite(pixels: np.ndarray) -> int:
    return int(np.count_nonzero(~np.isfinite(pixels)))


def hit_mask(ref, instance: int | None = None) -> np.ndarray:
    """(H, W) pixels whose reference camera ray hits anything (or the given instance)."""
    mask = np.zeros(ref.hits.width * ref.hits.height, dtype=bool)
    pixels = ref.hits.pixels if instance is None else ref.hits.pixels[ref.hits.instance == instance]
    mask[pixels] = True
    return mask.reshape(ref.hits.height, ref.hits.width)


def _dilate(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one pixel (8-neighbourhood)."""
    padded = np.pad(mask, 1)
    h, w = mask.shape
    return np.any([padded[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=0)


def interior(ref) -> np.ndarray:
    """(H, W) hit pixels away from edges: neither on a silhouette (a neighbour shows another
    instance or nothing) nor in any light's shadow-edge band, both dilated by a pixel. There a
    pixel's value depends on where exactly the edge falls; everywhere else the rasterizer must
    agree with the reference closely."""
    ids = np.full(ref.hits.width * ref.hits.height, -1, dtype=np.int64)
    ids[ref.hits.pixels] = ref.hits.instance
    ids = ids.reshape(ref.hits.height, ref.hits.width)
    padded = np.pad(ids, 1, mode="edge")
    h, w = ids.shape
    silhouette = np.any([padded[dy:dy + h, dx:dx + w] != ids for dy in range(3) for dx in range(3)], axis=0)
    edges = _dilate(silhouette)
    for vis in ref.visibility.values():
        edges |= edge_band(vis)
    return (ids >= 0) & ~edges


def interior_error(image: np.ndarray, ref, mask: np.ndarray | None = None) -> float:
    """Largest |rendered - reference| over the interior pixels (RGB), relative to the reference's peak."""
    use = interior(ref) if mask is None else interior(ref) & mask
    peak = float(np.max(ref.beauty[..., :3]))
    if not use.any() or peak == 0.0:
        return float(np.max(np.abs(image[..., :3][use]), initial=0.0))
    return float(np.max(np.abs(image[..., :3] - ref.beauty[..., :3])[use])) / peak


def instance_index(scene: Scene, path: str) -> int:
    return [i.path for i in scene.instances].index(path)


# -- the closed-form energy bound ----------------------------------------------------------------

def radiance_bound(scene: Scene, t: float) -> float:
    """Upper bound of any pixel's radiance at ``t`` (docs/radiometry.md):

        L <= max(emissive) + max(k_d) * (ambient + dome) + sum over lights of
             J / d_min^2 * max(k_d/pi + k_s)       (sphere, rect, disk: J(theta_e) <= J)
             E * max(k_d/pi + k_s)                 (distant)

    since cos <= 1, lobe <= 1, cone and focus <= 1 and shadows only remove light; d_min is the
    distance from the light to the nearest instance's world bounding box (inf when inside one).
    """
    state = frame_state(scene, t)
    terms = [surface_terms(state.materials[inst.material]) for inst in state.instances if inst.visible]
    per_lobe = max((float(np.max(kd / math.pi + ks)) for kd, ks, _ in terms), default=0.0)
    max_kd = max((float(np.max(kd)) for kd, _, _ in terms), default=0.0)
    emissive = max(float(np.max(np.asarray(m.emissive_color))) for m in state.materials)
    ambient = float(np.max(np.asarray(state.ambient)))
    total = emissive + max_kd * ambient
    boxes = [world_box(scene.meshes[data.mesh].bounds, np.asarray(inst.transform, dtype=np.float64))
             for inst, data in zip(state.instances, scene.instances) if inst.visible]
    for light in state.lights:
        if not light.visible:
            continue
        power = float(np.max(light.emission.rgb))
        if light.kind == DOME:
            total += max_kd * power
        elif light.kind == DISTANT:
            total += power * per_lobe
        else:
            p = np.asarray(light.transform, dtype=np.float64)[:3, 3]
            d = min(float(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0))) for lo, hi in boxes)
            total += math.inf if d == 0.0 else power / (d * d) * per_lobe
    return total


# -- EXR determinism ----------------------------------------------------------------------------

# OpenImageIO stamps each EXR with the wall-clock "DateTime" (YYYY:MM:DD HH:MM:SS): two writes
# a second apart differ there and nowhere else. test_exr_bytes_do_not_depend_on_the_clock holds that
# against the renderer; everywhere else the stamp is blanked before comparing bytes.
_DATETIME = re.compile(rb"\d{4}:\d\d:\d\d \d\d:\d\d:\d\d")


def exr_bytes(path: Path) -> bytes:
    """The file's bytes with OIIO's DateTime stamp blanked."""
    return _DATETIME.sub(b"0000:00:00 00:00:00", path.read_bytes(), count=1)


def exr_twice(scene: Scene, frames: list[float], folder: Path, ctx: moderngl.Context, size: int = SIZE,
              half: bool = True, **settings: Any) -> tuple[int, list[np.ndarray]]:
    """Write ``frames`` twice: with ``renderer.render`` (its own, fresh GL context) and with the
    same frame loop on the session's context (used by other renders before). Returns the number
    of frames whose files differ in any byte but the DateTime stamp, and the first writing's pixels
    as read back."""
    a, b = folder / "fresh", folder / "shared"
    renderer.render(scene, frames, str(a / "f.####.exr"), width=size, height=size, half=half, aovs=("shadow",),
                    **settings)
    render_sequence(scene, frames, str(b / "f.####.exr"),
                    RenderSettings(width=size, height=size, half=half, aovs=("shadow",), **settings),
                    show_progress=False, ctx=ctx)
    files = sorted(a.glob("*.exr"))
    assert len(files) == len(frames)
    differ = sum(exr_bytes(f) != exr_bytes(b / f.name) for f in files)
    return differ, [read_exr(f)[0] for f in files]


def _rmse(image: np.ndarray, ref: np.ndarray) -> float:
    """RGB RMSE relative to the reference's RMS; absolute where the reference is all black."""
    if not np.any(ref[..., :3]):
        return float(np.sqrt(np.mean(image[..., :3].astype(np.float64) ** 2)))
    return relative_rmse(image, ref)


# -- the per-case check -------------------------------------------------------------------------

@dataclass
class CaseRun:
    """One case rendered and measured: frames, references and the shared numbers."""

    scene: Scene
    renderer: Renderer
    frames: dict[float, np.ndarray]
    refs: dict[float, Any]
    numbers: dict[str, float] = field(default_factory=dict)

    def mismatch(self, t: float, path: str, exclude: np.ndarray | None = None):
        """Shadow AOV of ``path`` at ``t`` against the reference's visibility (benchmarks'
        metric: pixels on the other side of 0.5, outside the reference's edge band)."""
        truth = self.refs[t].visibility[path]
        if exclude is not None:
            truth = np.where(exclude, np.nan, truth)
        return visibility_mismatch(aov(self.renderer, self.frames[t], path), truth)


def run_case(name: str, ctx: moderngl.Context, folder: Path, record_property: Record, *,
             frames: list[float] | None = None, size: int = SIZE, half: bool = True, bound: bool = True,
             **settings: Any) -> CaseRun:
    """Render case ``name``, measure and assert what every case must hold:

    - finite: no NaN or inf in any channel of the float frames nor of the EXRs read back;
    - energy: no pixel above :func:`radiance_bound` (where the bound is finite and ``bound``);
    - determinism: the EXRs of two renders are byte-identical.

    Also measures, without asserting (the case's test does, with its own tolerance), against the
    exact reference: the beauty's relative RMSE (absolute against an all-black reference), its
    largest interior error (:func:`interior_error`) and each shadowed light's AOV mismatch (worst
    frame).
    """
    scene = load_case(name)
    frames = frames or frames_of(scene)
    r, images = render_frames(scene, ctx, frames, size, **settings)
    refs = {t: reference(scene, t, size, size) for t in frames}
    differ, written = exr_twice(scene, frames, folder, ctx, size, half, **settings)
    run = CaseRun(scene, r, images, refs)
    limits = [radiance_bound(scene, t) for t in frames]
    peak = max(float(np.max(np.where(np.isfinite(p[..., :3]), p[..., :3], 0.0))) for p in images.values())
    n = run.numbers
    n.update(nonfinite=sum(nonfinite(p) for p in images.values()), exr_nonfinite=sum(nonfinite(p) for p in written),
             exr_frames_differing=differ, peak_radiance=peak, radiance_bound=max(limits),
             rel_rmse=max(_rmse(images[t], refs[t].beauty) for t in frames),
             interior_error=max(interior_error(images[t], refs[t]) for t in frames))
    for s in r.plan.shadowed:
        worst = max((run.mismatch(t, s.path) for t in frames), key=lambda m: m.fraction)
        n[f"mismatch[{s.path.rsplit('/', 1)[-1]}]"] = worst.fraction
    record(record_property, case=name, **n)
    assert n["nonfinite"] == 0, f"{name}: {n['nonfinite']} NaN/inf values in the rendered frames"
    assert n["exr_nonfinite"] == 0, f"{name}: {n['exr_nonfinite']} NaN/inf values in the EXRs"
    assert differ == 0, f"{name}: {differ} of {len(frames)} EXRs differ between two renders"
    if bound:
        for t, limit in zip(frames, limits):
            top = float(np.max(images[t][..., :3]))
            assert top <= limit * (1.0 + 1e-5), f"{name} t={t}: radiance {top:.6g} above the bound {limit:.6g}"
    return run


def gl_object_count() -> int:
    """Live moderngl objects in the process (moderngl keeps no counter; the Python wrappers are
    garbage-collected objects, so the collector can count them)."""
    kinds = tuple(getattr(moderngl, k) for k in ("Buffer", "VertexArray", "Texture", "TextureArray", "TextureCube",
                                                  "Texture3D", "Framebuffer", "Renderbuffer", "Program", "Sampler",
                                                  "Query", "Scope", "ComputeShader", "Context")
                  if hasattr(moderngl, k))
    return sum(isinstance(o, kinds) for o in gc.get_objects())


def rss_mib() -> float:
    """Current resident set size of this process (Linux /proc)."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * 4096 / 2 ** 20

