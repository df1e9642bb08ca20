"""The frame loop: ``Renderer`` composes the passes of renderer/gl/ for one scene on one GL context.

``Renderer`` draws single frames (scripts and tests use it directly, and can drive its lights
through ``renderer.registry``); ``render_sequence`` renders a frame list into an EXR sequence with
progress and a background writer.

Each frame starts from one FrameState (renderer/scene/frame.py): the registry's lights evaluated
once at t, overrides applied. Then the shadow pass (renderer/gl/shadow_pass.py) draws the tiles of
the lights that cast, the light block is packed with their slots, the main pass
(renderer/gl/main_pass.py) draws the geometry uploaded once (renderer/gl/geometry.py), and frame
output (renderer/gl/frame_output.py) reads the pixels back. The plan's Variant decides which of
these exist. Editing ``renderer.scene`` after the Renderer exists is refused: scripts drive the registry.
"""
from __future__ import annotations

import json
import math
import logging
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from dataclasses import replace as dataclass_replace
from pathlib import Path
from typing import Any, Callable, Iterator

import moderngl
import numpy as np

from .lighting.environment import needs_sh, prepare_environment
from .errors import LucesError, RenderError, UsageError
from .frames import output_paths
from .gl import light_block
from .gl.context import create_context, egl_device, renderer_string
from .gl.counters import Counters
from .gl.frame_output import FrameOutput, overflows_half, scene_hash
from .gl.geometry import SceneGeometry
from .gl.main_pass import MainPass
from .gl.registry import ShaderRegistry
from .gl.shadow_pass import ShadowPass
from .io.exr import BackgroundWriter, check_frame_path, check_writable
from .io.sequence import FrameKind, check_existing, remove_dead_temps, remove_own_temps, resume_reason
from .io.sequence_lock import SequenceLock, lock_path
from .limits import FLOAT32_MAX, MAX_RESOLUTION
from .plan import FrameWork, Plan, PlanSettings, make_plan
from .plan.antialiasing import MSAA_COUNTS, MSAA_FILTERS
from .plan.textures import DEFAULT_TEXTURE_BUDGET_BYTES
from .progress import progress
from .scene import DOME, Light, Scene, ShadowSettings
from .scene.frame import FrameState, frame_state
from .scene.radiometry import Emission
from .usershaders.contract import BUILTIN_SURFACE_MODELS
from .lighting.sh_transfer import compute_transfer
from .version import __version__
from .shadows.atlas import DEFAULT_BUDGET_BYTES
from .shadows.settings import MAX_SHADOW_RESOLUTION, MIN_SHADOW_RESOLUTION


@dataclass
class RenderSettings:
    width: int = 1280
    height: int = 720
    camera: str | None = None
    half: bool = True
    specular_model: str | None = None  # None: the scene's
    shadow_resolution: int | None = None  # None: each light's luces:shadow:resolution
    shadow_filter: str | None = None  # None: each light's luces:shadow:filter
    shadow_budget_mib: int = DEFAULT_BUDGET_BYTES >> 20
    shadow_reuse: bool = True
    texture_budget_mib: int = DEFAULT_TEXTURE_BUDGET_BYTES >> 20  # GPU memory for material textures
    texture_anisotropy: float | None = None  # most anisotropic taps (clamped to the GL's); 1: trilinear only;
    # None: 16, or 1 on llvmpipe, whose anisotropic filter blurs magnified textures (renderer/gl/textures.py)
    aovs: tuple[str, ...] = ()
    sh_per_vertex: bool | None = None  # None: as the DomeLights say
    supersample: int = 1  # k: render k x k samples per pixel and average them
    msaa: int = 1  # N coverage samples per (supersampled) pixel, shaded once (renderer/gl/msaa.py); 1: off
    msaa_filter: str = "box"  # how MSAA's samples are resolved: box or blackman-harris
    reversed_depth: bool = True  # reversed float depth in the main pass where the GL offers it (renderer/gl/depth.py)
    shadow_slope_clamp: bool = True  # casters' slope offset clamped where the GL can (renderer/gl/shadows.py)
    instancing: bool = True  # a PointInstancer's groups in one instanced call each; False: one draw per instance
    shader_paths: tuple[str, ...] = ()  # --shader-path: folders user shader files are looked up in
    shader_remap: dict[str, str] = field(default_factory=dict)  # a render job's shader file -> replacement
    exposure: float = 0.0  # --exposure: stops added to the camera's (the beauty is scaled, AOVs are not)

    def plan_settings(self) -> PlanSettings:
        return PlanSettings(width=self.width, height=self.height, specular_model=self.specular_model,
                            shadow_resolution=self.shadow_resolution, shadow_filter=self.shadow_filter,
                            shadow_budget_bytes=self.shadow_budget_mib << 20, shadow_reuse=self.shadow_reuse,
                            aovs=tuple(self.aovs), sh_per_vertex=self.sh_per_vertex,
                            texture_budget_bytes=self.texture_budget_mib << 20, instancing=self.instancing,
                            supersample=self.supersample, msaa=self.msaa, msaa_filter=self.msaa_filter)

    def validate(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1 or value > MAX_RESOLUTION:
                raise UsageError(f"{name} {value!r} is outside 1..{MAX_RESOLUTION}",
                                 hint=f"use a resolution of at most {MAX_RESOLUTION}x{MAX_RESOLUTION}")
        res = self.shadow_resolution
        if res is not None and (not isinstance(res, int) or not MIN_SHADOW_RESOLUTION <= res <= MAX_SHADOW_RESOLUTION):
            raise UsageError(f"shadow resolution {res!r} is not an integer in {MIN_SHADOW_RESOLUTION}..{MAX_SHADOW_RESOLUTION}",
                             hint="use a power of two such as 1024")
        if not (isinstance(self.exposure, (int, float)) and math.isfinite(self.exposure) and abs(self.exposure) <= 64):
            raise UsageError(f"exposure {self.exposure!r} is not a number of stops in -64..64",
                             hint="e.g. --exposure -2 for a quarter of the light")
        if not isinstance(self.supersample, int) or not 1 <= self.supersample <= 8:
            raise UsageError(f"supersample {self.supersample!r} is not an integer in 1..8",
                             hint="1 (default), 2 or 4 samples per pixel side")
        if max(self.width, self.height) * self.supersample > MAX_RESOLUTION:
            raise UsageError(f"{self.width}x{self.height} at {self.supersample}x supersampling exceeds "
                             f"{MAX_RESOLUTION} pixels per side", hint="lower the resolution or the supersampling")
        if not isinstance(self.msaa, int) or isinstance(self.msaa, bool) or self.msaa not in MSAA_COUNTS:
            raise UsageError(f"msaa {self.msaa!r} is not one of {', '.join(map(str, MSAA_COUNTS))} samples per pixel",
                             hint="--msaa 4 or --msaa 8 (1, the default, is off)")
        if self.msaa_filter not in MSAA_FILTERS:
            raise UsageError(f"msaa filter {self.msaa_filter!r} is not one of {', '.join(MSAA_FILTERS)}",
                             hint="--msaa-filter box (the default) or blackman-harris")
        if not isinstance(self.shadow_budget_mib, int) or self.shadow_budget_mib < 1:
            raise UsageError(f"shadow budget {self.shadow_budget_mib!r} MiB must be a positive integer",
                             hint="the default is 256")




class Renderer:
    """One scene on one GL context; call ``frame(t)`` for each time code."""

    def __init__(self, scene: Scene, settings: RenderSettings | None = None,
                 ctx: moderngl.Context | None = None, frames: list[float] | None = None, *,
                 shader_folder: Path | None = None, script_shadows: bool = False) -> None:
        """``shader_folder``: another folder of the same shader files to compile instead of
        shaders/ (shader development; benchmarks/shader_costs.py times edited copies).
        ``script_shadows``: compile the shadow code with every filter, so that a script may add
        any shadow (``registry.create_shadow``) to a scene whose own lights need less."""
        self.scene = scene
        self.settings = settings or RenderSettings()
        self.settings.validate()
        if any(needs_sh(light) and light.dome.radiance_sh is None for light in scene.lights):
            prepare_environment(scene, scene.up_axis)
        self.camera = scene.camera(self.settings.camera)
        frames = list(frames) if frames is not None else [float(scene.start)]
        self._plan_settings = dataclass_replace(self.settings.plan_settings(), script_shadows=script_shadows)
        self.plan: Plan = make_plan(scene, frames, self._plan_settings, self.camera)
        self._work = {w.time: w for w in self.plan.frames}
        self._owns_ctx = ctx is None
        self.ctx = ctx or create_context()
        self.gl_renderer = renderer_string(self.ctx)
        self.counters = Counters()
        self.frame_counters: dict[str, int] = {}
        variant = self.plan.variant
        self.registry = ShaderRegistry(self.ctx) if shader_folder is None else ShaderRegistry(self.ctx, shader_folder)
        self.registry.variant, self.registry.shadow_filter = variant.defines(), self.settings.shadow_filter
        self.registry.supersample = self.settings.supersample
        self.registry.search_paths = tuple(Path(p) for p in self.settings.shader_paths)
        self.registry.shader_remap = dict(self.settings.shader_remap)
        self.registry.surface_model = BUILTIN_SURFACE_MODELS["phong" if variant.specular_phong else "blinn"]
        self.registry.register_materials(scene.materials)
        self.scene_light_ids = [self.registry.register_light(light) for light in scene.lights]
        self._scene_lights = [_light_fields(light) for light in scene.lights]
        depth_program = self.registry.program("depth") if variant.shadows else None
        stats = scene.environment_stats
        if stats is not None:
            self.counters.sh_projections, self.counters.sh_cache_hits = stats.projections, stats.cache_hits
        transfers = compute_transfer(scene) if variant.sh_shadowed else None
        if transfers is not None:
            self.plan.left_out.extend(transfers.left_out)
        self.geometry = SceneGeometry(self.ctx, scene, depth_program, transfers, variant.vertex_color,
                                      variant.textures, variant.instanced)
        self.counters.bytes_uploaded += self.geometry.bytes_uploaded
        instanced_depth = self.registry.program("depth", {"INSTANCED": ""}) \
            if variant.instanced and depth_program is not None else None
        self.shadow_pass = None if depth_program is None else ShadowPass(
            self.ctx, scene, self.plan, self._plan_settings, self.camera, self.scene_light_ids, depth_program,
            self.geometry, self.counters, self.settings.shadow_slope_clamp, instanced_depth)
        self.main_pass = MainPass(self.ctx, self.registry, variant, scene, self.geometry, self.settings, self.counters)
        for index in range(len(scene.materials)):  # every variant compiled before the first frame
            self.registry.check_program(self.main_pass.program_for(index), index)
        for index in self.main_pass.instanced_materials():
            self.registry.check_program(self.main_pass.program_for(index, instanced=True), index)
        self.counters.programs_compiled = self.registry.compiles
        self.output = FrameOutput(self.main_pass, self.plan, scene, self.camera, self.settings, self.gl_renderer)

    # What tests and scripts read of the passes.
    @property
    def program(self) -> moderngl.Program:
        return self.main_pass.program

    @property
    def atlas(self) -> Any:
        """The shadow atlas (renderer/gl/shadows.py), or None where the variant has no shadow code."""
        return None if self.shadow_pass is None else self.shadow_pass.atlas

    @property
    def sh_ubo(self) -> moderngl.Buffer | None:
        return self.main_pass.sh_ubo

    @property
    def color_targets(self) -> list[moderngl.Renderbuffer]:
        return self.main_pass.color_targets

    @property
    def depth(self) -> Any:
        """The main pass's depth buffer (renderer/gl/depth.py)."""
        return self.main_pass.depth

    def frame_state(self, t: float) -> FrameState:
        """The frame at ``t``: every registered light evaluated once, with the script's overrides."""
        self._check_scene_unchanged()
        lights = self.registry.light_states(t)
        self.counters.light_evaluations += len(lights)
        return frame_state(self.scene, t, lights)

    def _check_scene_unchanged(self) -> None:
        """Scripts change lights through the registry; an edit of the Scene's lights would
        bypass the plan's shadow views and the compiled variant, so it is an error."""
        lights = self.scene.lights
        if len(lights) != len(self._scene_lights):
            raise UsageError(f"renderer.scene.lights went from {len(self._scene_lights)} to {len(lights)} lights "
                             "after the Renderer was made",
                             hint="add lights with renderer.registry.create_light(...)")
        for index, (light, before) in enumerate(zip(lights, self._scene_lights)):
            now = _light_fields(light)
            if any(a is not b for a, b in zip(now, before)):
                raise UsageError(f"renderer.scene.lights[{index}] ({before[0].path}) was edited after the Renderer "
                                 "was made", hint=f"drive it through renderer.registry.update_light("
                                                  f"{self.scene_light_ids[index]}, ...) or update_shadow")

    def work_for(self, t: float) -> FrameWork:
        """The plan's work for ``t``; times outside the planned frames are planned on the spot."""
        if t not in self._work:
            extra = make_plan(self.scene, [t], self._plan_settings, self.camera)
            self._work[t] = extra.frames[0]
        return self._work[t]

    def frame(self, t: float, half: bool = False) -> np.ndarray:
        """Render time code ``t``: (height, width, 4) float32 scene-linear RGBA, top row first.

        With the shadow AOV on, further channels follow RGBA: one visibility per shadowed light.
        ``half`` asks for float16 pixels, as a half EXR stores them (see ``read_back``).
        """
        before = asdict(self.counters)
        state = self.prepare(t)
        self.state = state
        self.draw_main(state)
        pixels = self.read_back(half)
        after = asdict(self.counters)
        per_scene = ("programs_compiled", "sh_projections", "sh_cache_hits")
        self.frame_counters = {k: after[k] - before[k] for k in after if k not in per_scene}
        return pixels

    def prepare(self, t: float) -> FrameState:
        """Everything before the main pass: the frame state, shadow maps, the light block, uniforms."""
        state = self.frame_state(t)
        slots: dict[int, light_block.ShadowSlot] = {}
        if self.shadow_pass is not None:
            self.shadow_pass.sync_layout(state)
            slots = self.shadow_pass.draw_shadows(self.work_for(t), state)
        lights = [(light, slots.get(light.id, light_block.NO_SHADOW)) for light in state.lights
                  if light.enabled and light.visible]
        domes = [light for light, _ in lights if light.kind == DOME]
        self.main_pass.upload_environment(state.ambient, domes)
        # The plan's slots at least (the unrolled shadowed prefix reads them), more where scripts added shadows.
        variant = self.plan.variant
        slots = light_block.slot_lights(lights, variant.shadowed_slots, slot_filters=variant.shadow_slot_filters)
        self.main_pass.upload_lights(light_block.pack(slots), slots)
        if self.shadow_pass is not None:
            self.main_pass.bind_atlas(self.shadow_pass.atlas)
        self.main_pass.set_camera(state.camera(self.camera.path), state)
        return state

    def draw_main(self, state: FrameState) -> None:
        """The main pass: every visible instance, lit by the light block (and shadow atlas)."""
        self.main_pass.draw(state)
        self.counters.frames += 1

    def read_back(self, half: bool = False) -> np.ndarray:
        """The frame's pixels, top row first (renderer/gl/frame_output.py; float16 with ``half``
        where every value fits)."""
        return self.output.read_back(half)

    def channel_names(self) -> list[str]:
        return self.output.channel_names()

    def metadata(self, t: float, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """The EXR metadata of frame ``t``, with this renderer's counters."""
        counters = {"frame": self.frame_counters, "programs_compiled": self.registry.compiles,
                    "sh_projections": self.counters.sh_projections, "sh_cache_hits": self.counters.sh_cache_hits}
        return self.output.metadata(t, counters, extra)

    def settings_json(self) -> str:
        """The settings as the EXR metadata ``luces:settings`` holds them."""
        return self.output.settings_json()

    def release(self) -> None:
        self.geometry.release()
        self.main_pass.release()
        if self.shadow_pass is not None:
            self.shadow_pass.release()
        if self._owns_ctx:
            self.ctx.release()  # a context made here is this renderer's to free (about 70 MiB on llvmpipe)


def _light_fields(light: Light) -> tuple:
    """The light and every value it holds, to tell an edit of it (compared by identity)."""
    return (light, *(getattr(light, f.name) for f in fields(Light)),
            *(getattr(light.shadow, f.name) for f in fields(ShadowSettings)))


@dataclass(frozen=True)
class FrameFailure:
    """A frame that failed alone: its time and its located error as text (it crosses processes)."""

    frame: float
    error: str  # str() of the LucesError: file, prim path or pointer, message and hint
    where: str = ""  # the prim path or JSON pointer alone, for tables


@dataclass
class RenderResult:
    frames: dict[float, np.ndarray] = field(default_factory=dict)  # only when no output was given
    files: list[Path] = field(default_factory=list)
    ms_per_frame: list[float] = field(default_factory=list)
    counters: Counters = field(default_factory=Counters)
    gl_renderer: str = ""
    wall_seconds: float = 0.0  # whole call, setup included
    setup_seconds: float = 0.0  # loading GL, compiling, uploading geometry: before the first frame
    float_frames: list[float] = field(default_factory=list)  # written as float: values beyond half's range
    failed: list[FrameFailure] = field(default_factory=list)  # frames that failed alone; the others went on
    resumed: list[float] = field(default_factory=list)  # --resume: frames already there from this job, skipped
    redone: list[tuple[float, str]] = field(default_factory=list)  # --resume: frames there from another job, and why

    def add(self, part: "RenderResult") -> None:
        """Fold in the result of a chunk rendered elsewhere (a Dask worker: renderer/distributed/)."""
        self.files += part.files
        self.ms_per_frame += part.ms_per_frame
        self.float_frames += part.float_frames
        self.failed += part.failed
        for f in fields(Counters):
            setattr(self.counters, f.name, getattr(self.counters, f.name) + getattr(part.counters, f.name))
        self.gl_renderer = self.gl_renderer or part.gl_renderer
        self.setup_seconds = max(self.setup_seconds, part.setup_seconds)


class FramesFailed(RenderError):
    """Some frames failed alone (``result.failed``); the others were written (``result.files``)."""

    def __init__(self, result: RenderResult) -> None:
        result.failed.sort(key=lambda f: f.frame)
        first = result.failed[0]
        done = len(result.files)
        super().__init__(f"{len(result.failed)} frames failed, {done} written (first: {first.error})",
                         hint="fix the scene at those frames and render them again with --resume")
        self.result = result


def job_metadata(scene: Scene, settings: RenderSettings) -> dict[str, str]:
    """What every EXR of this job records about the job (renderer/gl/frame_output.py), known before
    any GL: ``--resume`` keeps an existing frame only when these match."""
    return {"luces:sceneHash": scene_hash(scene), "luces:settings": json.dumps(asdict(settings), sort_keys=True),
            "luces:version": __version__}


def render_sequence(scene: Scene, frames: list[float], output: str | None, settings: RenderSettings,
                    show_progress: bool = True, ctx: moderngl.Context | None = None,
                    on_frame: Callable[[float, np.ndarray], None] | None = None,
                    on_plan: Callable[[Plan], None] | None = None, overwrite: bool = False,
                    warn: Callable[[str], None] | None = None, *, resume: bool = False, fail_fast: bool = False,
                    device: int | None = None, client: Any = None, chunk: int | None = None,
                    scene_file: str | Path | None = None, strict: bool = False) -> RenderResult:
    """Render ``frames`` to EXRs named by the ``output`` pattern (or keep them in memory).

    Into a file sequence, the render holds the sequence's lock (renderer/io/sequence_lock.py),
    clears dead renders' temporary files and refuses to mix its frames with another render's
    unless ``overwrite`` (renderer/io/sequence.py); on every way out its own temporary files go.
    ``resume`` skips frames already there from this job (``job_metadata``) and renders the others,
    reporting those it replaces (``result.redone``). A frame whose rendering fails (a LucesError)
    fails alone: the others are rendered, then FramesFailed lists the failures; ``fail_fast``
    stops at the first. ``device``: the EGL device (renderer/gl/context.py; default
    LUCES_EGL_DEVICE), recorded in the EXRs. ``client``: a Dask client; the frames are rendered on
    its workers in contiguous chunks of ``chunk`` frames (renderer/distributed/), each worker
    reading ``scene_file`` (default ``scene.source``; a render job's path, to keep its changes) by
    its path (``strict`` as for loading it here): edits made to ``scene`` in memory do not travel.
    ``on_frame`` sees each frame's pixels as written: float16 for a half EXR, else float32.
    ``warn`` gets those one-line notes (default: the ``luces`` logger).
    """
    warn = warn or logging.getLogger("luces").warning
    if not frames:
        raise UsageError("no frames to render", hint="name frames with --frames, or give the scene a time range "
                                                     "whose end is not before its start")
    start = time.perf_counter()
    result = RenderResult()
    if output is None:
        if client is not None or resume:
            raise UsageError("a distributed or resumed render needs an output pattern", hint="pass -o out/name.####.exr")
        _render_frames(scene, frames, None, list(range(len(frames))), settings, result, show_progress, ctx, on_frame,
                       on_plan, overwrite, fail_fast, device, warn)
    else:
        with sequence_output(output, frames, warn) as paths:
            todo = resume_frames(scene, settings, frames, paths, result) if resume else list(range(len(frames)))
            for t, why in result.redone:
                warn(f"--resume: rendering frame {t:g} again: {why}")
            if client is not None:
                from .distributed.pool import render_on_client

                render_on_client(client, scene, scene_file or scene.source, frames, output, paths, todo, settings,
                                 result, overwrite=overwrite,
                                 fail_fast=fail_fast, chunk=chunk, strict=strict, show_progress=show_progress,
                                 warn=warn)
            elif todo:
                _render_frames(scene, frames, (output, paths), todo, settings, result, show_progress, ctx, on_frame,
                               on_plan, overwrite, fail_fast, device, warn)
    result.wall_seconds = time.perf_counter() - start
    if result.failed:
        raise FramesFailed(result)
    return result


@contextmanager
def sequence_output(output: str, frames: list[float], warn: Callable[[str], None]) -> Iterator[list[Path]]:
    """The frames' paths, with the sequence's lock held and dead renders' temporary files cleared,
    before and after (a worker killed mid-write leaves one); this process's own go on every way out."""
    paths = output_paths(output, frames)
    for path in paths:
        check_frame_path(path)
    folder = Path(output).parent
    check_writable(folder)
    with SequenceLock(lock_path(output), warn):
        try:
            remove_dead_temps(folder, warn)
            yield paths
        finally:
            remove_own_temps(folder)
            remove_dead_temps(folder, logging.getLogger("luces").info)


def planned_kind(scene: Scene, frames: list[float], settings: RenderSettings) -> FrameKind:
    """The FrameKind this job's frames will have, from the plan alone (no GL): what a client that
    renders nothing itself checks the output folder against."""
    camera = scene.camera(settings.camera)
    plan = make_plan(scene, frames, settings.plan_settings(), camera)
    output = FrameOutput(None, plan, scene, camera, settings, "")  # channel names need no main pass
    return FrameKind(settings.width, settings.height, frozenset(output.channel_names()),
                     json.loads(job_metadata(scene, settings)["luces:settings"]))


def resume_frames(scene: Scene, settings: RenderSettings, frames: list[float], paths: list[Path],
                  result: RenderResult) -> list[int]:
    """Indices of the frames ``--resume`` must render; the others go to ``result.resumed``, and
    frames there from another job, to be replaced, to ``result.redone`` with the reason."""
    expected = job_metadata(scene, settings)
    todo = []
    for i, (t, path) in enumerate(zip(frames, paths)):
        why = resume_reason(path, expected)
        if why is None:
            result.resumed.append(t)
        else:
            todo.append(i)
            if why:
                result.redone.append((t, why))
    return todo


def _render_frames(scene: Scene, frames: list[float], output: tuple[str, list[Path]] | None, todo: list[int],
                   settings: RenderSettings, result: RenderResult, show_progress: bool,
                   ctx: moderngl.Context | None, on_frame: Callable[[float, np.ndarray], None] | None,
                   on_plan: Callable[[Plan], None] | None, overwrite: bool, fail_fast: bool, device: int | None,
                   warn: Callable[[str], None]) -> None:
    """The in-process frame loop of ``render_sequence``: the frames at ``todo``; ``output`` is
    (pattern, one path per frame) or None."""
    start = time.perf_counter()
    device = egl_device(device)
    own_ctx = ctx is None and device is not None
    if own_ctx:
        ctx = create_context(device)
    renderer = Renderer(scene, settings, ctx, frames)
    result.gl_renderer, result.setup_seconds = renderer.gl_renderer, time.perf_counter() - start
    writer = None
    try:
        if on_plan is not None:
            on_plan(renderer.plan)
        if output is not None:
            kind = FrameKind(settings.width, settings.height, frozenset(renderer.channel_names()),
                             json.loads(renderer.settings_json()))
            check_existing(output[0], output[1], kind, overwrite, warn,
                           replaced={output[1][frames.index(t)].name for t, _ in result.redone})
            writer = BackgroundWriter()
        items = [(frames[i], output[1][i] if output else None) for i in todo]
        with progress("render", len(items), enabled=show_progress) as bar:
            render_frames_into(renderer, items, writer, result, fail_fast=fail_fast, on_frame=on_frame,
                               advance=bar.advance, extra=device_metadata(device))
        if writer is not None:
            writer.close()
    except BaseException as exc:
        if writer is not None:  # frames already rendered are still written, unless interrupted
            writer.stop(keep_queued=not isinstance(exc, KeyboardInterrupt))
        raise
    finally:
        renderer.release()
        if own_ctx:
            ctx.release()
    result.counters = renderer.counters


def device_metadata(device: int | None) -> dict[str, Any]:
    """The EXR metadata naming the EGL device a frame was rendered on (none for the default display)."""
    return {} if device is None else {"luces:eglDevice": int(device)}


def render_frames_into(renderer: Renderer, items: list[tuple[float, Path | None]], writer: BackgroundWriter | None,
                       result: RenderResult, *, fail_fast: bool = False,
                       on_frame: Callable[[float, np.ndarray], None] | None = None,
                       advance: Callable[[str], None] = lambda note: None,
                       extra: dict[str, Any] | None = None) -> None:
    """Render each (time, path) with ``renderer`` and hand it to ``writer`` (or keep the pixels in
    ``result.frames`` where there is no writer). The one loop of every render, in-process or on a
    Dask worker. A frame whose rendering raises a LucesError (a non-finite frame, say) goes to
    ``result.failed`` and the loop goes on, or, with ``fail_fast``, stops there."""
    settings = renderer.settings
    for t, path in items:
        t0 = time.perf_counter()
        try:
            pixels = renderer.frame(t, half=settings.half and writer is not None)
            if pixels.dtype != np.float16 and not np.isfinite(pixels[..., :4]).all():
                raise _non_finite_frame(renderer, t, pixels)
        except LucesError as exc:
            result.failed.append(FrameFailure(t, str(exc), exc.where or ""))
            advance(f"frame {t:g} failed")
            if fail_fast:
                return
            continue
        result.ms_per_frame.append((time.perf_counter() - t0) * 1e3)
        if writer is not None and path is not None:
            half = settings.half and (pixels.dtype == np.float16 or not overflows_half(pixels))
            if settings.half and not half:
                result.float_frames.append(t)
            writer.submit(path, pixels, renderer.channel_names(), renderer.metadata(t, extra), half)
            result.files.append(path)
        else:
            result.frames[t] = pixels
        if on_frame is not None:
            on_frame(t, pixels)
        advance(f"frame {t:g}")


def _emission_fits(emitted: Emission) -> bool:
    """Whether a light's emission is finite in float32, as the shaders get it."""
    return bool(np.all(np.abs(emitted.rgb) <= FLOAT32_MAX))  # NaN fails too


def _non_finite_frame(renderer: Renderer, t: float, pixels: np.ndarray) -> RenderError:
    """The error for a frame whose beauty holds NaN or inf, naming the lights that cause it."""
    bad = int(np.count_nonzero(~np.isfinite(pixels[..., :4]).all(axis=-1)))
    lights = [light.path for light in renderer.state.lights if light.enabled and not _emission_fits(light.emission)]
    message = f"frame {t:g} holds NaN or inf in {bad} pixels, so it was not written; "
    if lights:
        return RenderError(message + f"the emission of {', '.join(lights)} at that time is beyond float32's range",
                           file=renderer.scene.source, where=lights[0],
                           hint="lower their intensity or exposure")
    return RenderError(message + "every light's emission is finite, so the shading overflows",
                       file=renderer.scene.source, hint="lower the brightest lights' intensity or exposure")
