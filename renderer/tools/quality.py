"""Error against run time: render one scene at a sweep of quality settings and measure each
against the exact reference (renderer/reference/), then find the Pareto front.

Used by ``luces quality`` and benchmarks; the reference is supersampled so that antialiasing is
measured too. Errors: relative RMSE of the beauty (RMSE / RMS of the reference), mean HDR-FLIP, and
per-light shadow mismatch (share of pixels whose visibility differs by more than 0.5).

The sweep is the table AXES: each row one setting and the values it takes (its first is the
default). default_sweep renders the defaults, each other value of each axis alone, and the few
combinations of COMBINED; a new axis is one field of QualitySetting and one row.
"""
from __future__ import annotations

import copy
import statistics
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable

import moderngl
import numpy as np

from ..errors import UsageError
from ..gl.context import create_context
from ..frame_loop import Renderer, RenderSettings
from ..scene import DISTANT, DOME, Scene

REFERENCE_SAMPLES = 4  # per pixel side: as fine as the finest supersampling swept


@dataclass(frozen=True)
class QualitySetting:
    """One point of the sweep: render settings plus per-light shadow kernel, cascades, contact
    shadows and SH order. The defaults are the renderer's."""

    label: str
    shadow_resolution: int = 1024
    shadow_filter: str | None = None  # None: each light's own (luces:shadow:filter, "auto" the plan's)
    kernel: int = 1
    supersample: int = 1
    msaa: int = 1  # coverage samples per pixel (renderer/gl/msaa.py), box resolve
    cascades: int = 0  # every distant light's luces:shadow:cascades (0: the plan chooses)
    contact: float = 0.0  # every shadowed light's luces:shadow:contact (m; 0: off)
    sh_order: int | None = None
    sh_per_vertex: bool | None = None
    shadow_budget_mib: int = 256

    def render_settings(self, width: int, height: int, camera: str | None) -> RenderSettings:
        """Every map is redrawn on every render (no reuse): the sweep renders each frame several
        times, and a frame's time is what it costs when its lights move."""
        return RenderSettings(width=width, height=height, camera=camera, shadow_resolution=self.shadow_resolution,
                              shadow_filter=self.shadow_filter, supersample=self.supersample, msaa=self.msaa,
                              sh_per_vertex=self.sh_per_vertex, shadow_budget_mib=self.shadow_budget_mib,
                              shadow_reuse=False, aovs=("shadow",))


@dataclass
class QualityResult:
    setting: QualitySetting
    ms_per_frame: float
    relative_rmse: float
    flip: float | None
    shadow_mismatch: dict[str, float] = field(default_factory=dict)
    pareto: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"setting": asdict(self.setting), "ms_per_frame": self.ms_per_frame,
                "relative_rmse": self.relative_rmse, "flip": self.flip,
                "shadow_mismatch_percent": self.shadow_mismatch, "pareto": self.pareto}


def _textured_dome(scene: Scene) -> bool:
    return any(light.kind == DOME and light.dome is not None and light.dome.texture is not None
               for light in scene.lights)


@dataclass(frozen=True)
class Axis:
    """One axis of the sweep: a QualitySetting field, the values it takes (the first its default),
    how a value reads in a result's label, and whether a scene has anything it changes."""

    field: str
    values: tuple
    label: Callable[[Any], str]
    applies: Callable[[Scene], bool] = lambda scene: True


AXES: tuple[Axis, ...] = (
    Axis("shadow_resolution", (1024, 256, 512, 2048), lambda v: f"res {v}"),
    Axis("shadow_filter", (None, "hard", "pcss"), str),  # None: auto, PCF at 1x
    Axis("kernel", (1, 2, 4), lambda v: f"kernel {v}"),
    Axis("cascades", (0, 1, 2, 3, 4), lambda v: "plan's cascades" if v == 0 else f"{v} cascade{'s' * (v > 1)}",
         lambda scene: any(light.kind == DISTANT for light in scene.lights)),
    Axis("contact", (0.0, 0.3), lambda v: f"contact {v:g} m"),
    Axis("supersample", (1, 2, 4), lambda v: f"ss{v}"),
    Axis("msaa", (1, 4), lambda v: f"msaa{v}"),
    Axis("sh_order", (None, 1, 2, 3, 4), lambda v: f"sh order {v}", _textured_dome),
    Axis("sh_per_vertex", (None, True), lambda v: "sh per-vertex", _textured_dome),
)
# Points that change several axes at once (field -> value), where the front usually lies.
COMBINED: tuple[dict[str, Any], ...] = (
    {"shadow_resolution": 2048, "supersample": 2},
    {"cascades": 1, "supersample": 2},
    {"contact": 0.3, "supersample": 2},
    {"shadow_resolution": 2048, "supersample": 4},
    {"shadow_resolution": 4096, "supersample": 4, "shadow_budget_mib": 1024},
    {"sh_order": 2, "sh_per_vertex": True},
)
_AXES = {axis.field: axis for axis in AXES}


def setting(**values: Any) -> QualitySetting:
    """The QualitySetting with these axis values (the others their defaults), labelled by them
    in the order of AXES ("defaults" for none)."""
    parts = [axis.label(values[axis.field]) for axis in AXES
             if axis.field in values and values[axis.field] != axis.values[0]]
    return QualitySetting(", ".join(parts) or "defaults", **values)


def default_sweep(scene: Scene) -> list[QualitySetting]:
    """The defaults, then each other value of each axis the scene uses, then COMBINED (those whose
    axes it uses)."""
    used = {axis.field for axis in AXES if axis.applies(scene)}
    sweep = [setting()]
    sweep += [setting(**{axis.field: value}) for axis in AXES if axis.field in used for value in axis.values[1:]]
    sweep += [setting(**values) for values in COMBINED if all(k in used or k not in _AXES for k in values)]
    return sweep


def _scene_for(scene: Scene, setting: QualitySetting) -> Scene:
    from ..lighting.environment import prepare_environment

    out = copy.deepcopy(scene)
    for light in out.lights:
        light.shadow = replace(light.shadow, kernel=setting.kernel, contact=setting.contact)
        if light.kind == DISTANT:
            light.shadow = replace(light.shadow, cascades=setting.cascades)
    if setting.sh_order is not None:
        out.lights = [light for light in out.lights if light.extracted_from is None]
        for light in out.lights:
            if light.kind == DOME and light.dome is not None and light.dome.texture is not None:
                light.dome.order = setting.sh_order
                light.dome.radiance_sh = None
        prepare_environment(out, out.up_axis)
    return out


def reference_frames(scene: Scene, frames: list[float], width: int, height: int, camera: str | None,
                     samples: int = REFERENCE_SAMPLES) -> dict[float, tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Exact beauty and visibility per frame, box-filtered from ``samples`` x ``samples`` rays a pixel."""
    try:
        from ..reference.shade import render as reference_render
    except ImportError as exc:
        raise UsageError("luces quality needs the exact reference (embreex)",
                         hint="pip install 'luces[reference]'") from exc
    out = {}
    for t in frames:
        ref = reference_render(scene, t, width * samples, height * samples, camera)

        def down(a: np.ndarray) -> np.ndarray:
            shape = (height, samples, width, samples) + a.shape[2:]
            return a.reshape(shape).mean(axis=(1, 3))
        out[t] = (down(ref.beauty.astype(np.float64)), {k: down(v.astype(np.float64)) for k, v in ref.visibility.items()})
    return out


def relative_rmse(test: np.ndarray, ref: np.ndarray) -> float:
    err = np.sqrt(np.mean((test[..., :3] - ref[..., :3]) ** 2))
    scale = np.sqrt(np.mean(ref[..., :3] ** 2))
    return float(err / scale) if scale > 0 else float(err)


def _flip(test: np.ndarray, ref: np.ndarray) -> float | None:
    luminance = ref[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    if float(luminance.max(initial=0.0)) <= 1e-30:
        return None
    import flip_evaluator

    _, mean, _ = flip_evaluator.evaluate(np.ascontiguousarray(ref[..., :3].clip(0, None), dtype=np.float32),
                                         np.ascontiguousarray(test[..., :3].clip(0, None), dtype=np.float32),
                                         "HDR", applyMagma=False)
    return float(mean)


def mark_pareto(results: list[QualityResult]) -> None:
    """A result is on the front when no other is at least as fast and as accurate, and better in one."""
    for r in results:
        r.pareto = not any(o is not r and o.ms_per_frame <= r.ms_per_frame and o.relative_rmse <= r.relative_rmse
                           and (o.ms_per_frame < r.ms_per_frame or o.relative_rmse < r.relative_rmse)
                           for o in results)


def run_sweep(scene: Scene, frames: list[float], width: int, height: int, camera: str | None = None,
              sweep: list[QualitySetting] | None = None, ctx: moderngl.Context | None = None,
              repeats: int = 3, reference_samples: int = REFERENCE_SAMPLES,
              on_result: Callable[[QualityResult], None] | None = None,
              references: dict[float, tuple[np.ndarray, dict[str, np.ndarray]]] | None = None) -> list[QualityResult]:
    """Every setting of ``sweep`` rendered on ``frames`` and measured against the reference
    (``references``: ``reference_frames``'s answer, where the caller has it already)."""
    sweep = sweep or default_sweep(scene)
    refs = references or reference_frames(scene, frames, width, height, camera, reference_samples)  # exact: independent of the settings
    ctx = ctx or create_context()  # one context for the sweep (a Renderer releases only contexts it made)
    results = []
    for setting in sweep:
        sc = _scene_for(scene, setting)
        r = Renderer(sc, setting.render_settings(width, height, camera), ctx, frames)
        names = [s.path for s in r.plan.shadowed]
        times, errors, flips, mismatch = [], [], [], {n: [] for n in names}
        for t in frames:
            r.frame(t)  # warm-up: first-frame shadow maps and caches
            samples = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                pixels = r.frame(t)
                r.ctx.finish()
                samples.append((time.perf_counter() - t0) * 1e3)
            times.append(statistics.median(samples))
            ref_beauty, ref_vis = refs[t]
            errors.append(relative_rmse(pixels, ref_beauty))
            flips.append(_flip(pixels, ref_beauty))
            for i, name in enumerate(names):
                ref_v = ref_vis.get(name)
                if ref_v is None:
                    continue
                ours = pixels[..., 4 + i]
                valid = np.isfinite(ref_v)
                if valid.any():
                    mismatch[name].append(100.0 * float(np.mean(np.abs(ours[valid] - ref_v[valid]) > 0.5)))
        r.release()
        valid_flips = [f for f in flips if f is not None]
        result = QualityResult(setting, statistics.median(times), float(np.mean(errors)),
                               float(np.mean(valid_flips)) if valid_flips else None,
                               {n: float(np.mean(v)) for n, v in mismatch.items() if v})
        results.append(result)
        if on_result is not None:
            on_result(result)
    mark_pareto(results)
    return results


def cheapest_within(results: list[QualityResult], budget: float) -> QualityResult | None:
    """The fastest result on the Pareto front whose relative RMSE meets ``budget``."""
    fitting = [r for r in results if r.pareto and r.relative_rmse <= budget]
    return min(fitting, key=lambda r: r.ms_per_frame) if fitting else None


def plot(results: list[QualityResult], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    for r in results:
        ax.scatter(r.ms_per_frame, r.relative_rmse, color="tab:red" if r.pareto else "tab:gray", zorder=3)
        ax.annotate(r.setting.label, (r.ms_per_frame, r.relative_rmse), fontsize=7, xytext=(4, 3),
                    textcoords="offset points")
    front = sorted((r for r in results if r.pareto), key=lambda r: r.ms_per_frame)
    ax.plot([r.ms_per_frame for r in front], [r.relative_rmse for r in front], color="tab:red", lw=1,
            label="Pareto front")
    ax.set_xlabel("ms per frame (median)")
    ax.set_ylabel("relative RMSE vs exact reference")
    ax.set_yscale("log")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
