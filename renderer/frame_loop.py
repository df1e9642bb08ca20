"""The frame loop: geometry uploaded once, then per frame the light block, the main pass and readback.

``Renderer`` draws single frames (scripts and tests use it directly, and can drive its lights
through ``renderer.registry``); ``render_sequence`` renders a frame list into an EXR sequence with
progress and a background writer.

Each frame starts from one FrameState (renderer/scene/frame.py): the registry's lights evaluated
once at t, overrides applied. The shadow pass, the light block and the frame's checks read it.
Shadow tiles belong to light ids: the plan's layout to begin with; when a script creates, deletes
or resizes a shadow the atlas is re-allocated with the tiles the lights now need (a texture, not a
recompile; every map is redrawn once then). A light the scene animates uses the plan's
precomputed views and keys; a light a script changed gets its views and key computed on the spot,
from the same digest, so its map is redrawn exactly when what it depends on changed. The light
block's header carries the shadowed-slot count, so the main pass needs no recompile either.
Editing ``renderer.scene`` after the Renderer exists is refused: scripts drive the registry.
"""
from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from dataclasses import replace as dataclass_replace
from pathlib import Path
from typing import Any, Callable

import moderngl
import numpy as np

from . import __version__
from .errors import RenderError, UsageError
from .frames import output_paths
from .gl import light_block
from .gl.context import create_context, renderer_string
from .gl.depth import MainDepth
from .gl.registry import ShaderRegistry
from .io.exr import BackgroundWriter, check_frame_path, check_writable
from .io.sequence import FrameKind, check_existing, remove_dead_temps, remove_own_temps
from .io.sequence_lock import SequenceLock, lock_path
from .progress import progress
from .gl.shadows import BYTES_PER_TEXEL, DEFAULT_BUDGET_BYTES, MAX_SHADOW_RESOLUTION, ShadowAtlas, pack_tiles
from . import sh
from .environment import needs_sh, prepare_environment, shader_coefficients, world_radiance_sh
from .plan import FrameWork, Plan, PlanSettings, Planner, ShadowedLight, make_plan
from .scene import DOME, Light, Scene, ShadowSettings, evaluate, in_shadow_link
from .scene.camera import fitted_clipping_range, projection_matrix, view_matrix
from .scene.frame import FrameState, frame_state
from .scene.radiometry import Emission
from .shadow_frusta import uses_cube
from .sh_transfer import compute_transfer
from .limits import FLOAT32_MAX, MAX_RESOLUTION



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
    aovs: tuple[str, ...] = ()
    sh_per_vertex: bool | None = None  # None: as the DomeLights say
    supersample: int = 1  # k: render k x k samples per pixel and average them
    reversed_depth: bool = True  # reversed float depth in the main pass where the GL offers it (renderer/gl/depth.py)
    shadow_slope_clamp: bool = True  # casters' slope offset clamped where the GL can (renderer/gl/shadows.py)

    def plan_settings(self) -> PlanSettings:
        return PlanSettings(width=self.width, height=self.height, specular_model=self.specular_model,
                            shadow_resolution=self.shadow_resolution, shadow_filter=self.shadow_filter,
                            shadow_budget_bytes=self.shadow_budget_mib << 20, shadow_reuse=self.shadow_reuse,
                            aovs=tuple(self.aovs), sh_per_vertex=self.sh_per_vertex)

    def validate(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1 or value > MAX_RESOLUTION:
                raise UsageError(f"{name} {value!r} is outside 1..{MAX_RESOLUTION}",
                                 hint=f"use a resolution of at most {MAX_RESOLUTION}x{MAX_RESOLUTION}")
        res = self.shadow_resolution
        if res is not None and (not isinstance(res, int) or not 16 <= res <= MAX_SHADOW_RESOLUTION):
            raise UsageError(f"shadow resolution {res!r} is not an integer in 16..{MAX_SHADOW_RESOLUTION}",
                             hint="use a power of two such as 1024")
        if not isinstance(self.supersample, int) or not 1 <= self.supersample <= 8:
            raise UsageError(f"supersample {self.supersample!r} is not an integer in 1..8",
                             hint="1 (default), 2 or 4 samples per pixel side")
        if max(self.width, self.height) * self.supersample > MAX_RESOLUTION:
            raise UsageError(f"{self.width}x{self.height} at {self.supersample}x supersampling exceeds "
                             f"{MAX_RESOLUTION} pixels per side", hint="lower the resolution or the supersampling")
        if not isinstance(self.shadow_budget_mib, int) or self.shadow_budget_mib < 1:
            raise UsageError(f"shadow budget {self.shadow_budget_mib!r} MiB must be a positive integer",
                             hint="the default is 256")


@dataclass
class Counters:
    """What the renderer actually did (checked against the plan)."""

    programs_compiled: int = 0
    frames: int = 0
    main_passes: int = 0
    shadow_passes: int = 0  # tiles drawn
    shadow_reuses: int = 0  # lights whose maps were reused on a frame
    bytes_uploaded: int = 0
    sh_projections: int = 0  # environment maps reduced to SH for this scene (renderer/environment.py)
    sh_cache_hits: int = 0  # ... of which came from the disk cache
    light_evaluations: int = 0  # lights evaluated (tracks, overrides, emission): one per light per frame


@dataclass
class _GpuMesh:
    vao: moderngl.VertexArray
    buffers: list[moderngl.Buffer]
    depth_vao: moderngl.VertexArray | None = None


def _f4(value: Any) -> bytes:
    """float32 bytes, as the GL reads uniforms."""
    return np.asarray(value, dtype=np.float32).tobytes()


def _material_terms(material: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """(k_d, k_s, exponent) from evaluated UsdPreviewSurface inputs, as docs/radiometry.md says."""
    diffuse = np.asarray(material.diffuse_color, dtype=np.float64)
    if material.use_specular_workflow:
        kd, ks = diffuse, np.asarray(material.specular_color, dtype=np.float64)
    else:
        metallic = float(np.clip(material.metallic, 0.0, 1.0))
        kd = diffuse * (1.0 - metallic)
        ks = 0.04 * (1.0 - metallic) + diffuse * metallic
    alpha = float(np.clip(float(material.roughness) ** 2, 1e-3, 1.0))
    return kd, ks, 2.0 / alpha ** 2 - 2.0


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
        self._planner = Planner(scene, [], self._plan_settings, self.camera)
        self._work = {w.time: w for w in self.plan.frames}
        self._owns_ctx = ctx is None
        self.ctx = ctx or create_context()
        self.gl_renderer = renderer_string(self.ctx)
        self.counters = Counters()
        self._uniform_cache: dict[tuple, dict[str, Any]] = {}
        self.registry = ShaderRegistry(self.ctx) if shader_folder is None else ShaderRegistry(self.ctx, shader_folder)
        self.registry.variant, self.registry.shadow_filter = self.plan.defines, self.settings.shadow_filter
        self.program = self.registry.program("surface", self.plan.defines)
        self.light_ubo = self.ctx.buffer(reserve=light_block.block_size())
        self.program["LightBlock"].binding = 0
        self.scene_light_ids = [self.registry.register_light(light) for light in scene.lights]
        self._scene_lights = [_light_fields(light) for light in scene.lights]
        self.atlas: ShadowAtlas | None = None
        self._atlas_keys: dict[int, str] = {}  # light id -> key of the map now in its tiles
        # light id -> the plan's tiles for the scene lights it shadows; _layout: the tiles now, by light id
        self._planned = {self.scene_light_ids[s.index]: s for s in self.plan.shadowed}
        self._layout = dict(self._planned)
        self.depth_program: moderngl.Program | None = None
        if "SHADOWS" in self.plan.defines:
            self.depth_program = self.registry.program("depth")
            self._allocate_atlas()
            self.program["ShadowBlock"].binding = 1
        self.sh_ubo: moderngl.Buffer | None = None
        if "SH_ORDER" in self.plan.defines:
            self.sh_order = int(self.plan.defines["SH_ORDER"])
            self.sh_ubo = self.ctx.buffer(reserve=16 * (self.sh_order + 1) ** 2)
            self.program["SHBlock"].binding = 2
        self.transfer_ubo: moderngl.Buffer | None = None
        self.transfers = None
        if "SH_SHADOWED" in self.plan.defines:
            self.transfers = compute_transfer(scene)
            self.plan.left_out.extend(self.transfers.left_out)
            self.transfer_ubo = self.ctx.buffer(reserve=16 * 9)
            self.program["SHRadianceBlock"].binding = 3
        self.counters.programs_compiled = self.registry.compiles
        stats = scene.environment_stats
        if stats is not None:
            self.counters.sh_projections, self.counters.sh_cache_hits = stats.projections, stats.cache_hits
        self.meshes = [self._upload(mesh) for mesh in scene.meshes]
        self.transfer_vaos: dict[int, tuple[moderngl.VertexArray, moderngl.Buffer]] = {}
        if self.transfers is not None:
            for index, transfer in self.transfers.per_instance.items():
                mesh = self.meshes[scene.instances[index].mesh]
                vbo = self.ctx.buffer(np.ascontiguousarray(transfer, dtype=np.float32).tobytes())
                self.counters.bytes_uploaded += vbo.size
                vao = self.ctx.vertex_array(
                    self.program, [(mesh.buffers[0], "3f 3f", "in_position", "in_normal"),
                                   (vbo, "3f 3f 3f 3f 3f 3f", "in_transfer0", "in_transfer1", "in_transfer2",
                                    "in_transfer_back0", "in_transfer_back1", "in_transfer_back2")],
                    index_buffer=mesh.buffers[1], index_element_size=4)
                self.transfer_vaos[index] = (vao, vbo)
        w, h = self.settings.width * self.settings.supersample, self.settings.height * self.settings.supersample
        limit = self.ctx.info["GL_MAX_RENDERBUFFER_SIZE"]
        if max(w, h) > limit:
            raise RenderError(f"{w}x{h} exceeds this GL's renderbuffer limit {limit}", hint="render smaller")
        self.shadow_targets = int(self.plan.defines.get("SHADOW_AOV_TARGETS", 0))
        self.geometry_target = "GEOMETRY_AOV_LOCATION" in self.plan.defines
        count = 1 + self.shadow_targets + int(self.geometry_target)
        self.color_targets = [self.ctx.renderbuffer((w, h), 4, dtype="f4") for _ in range(count)]
        self.depth = MainDepth(self.ctx, (w, h), self.settings.reversed_depth)
        self.fbo = self.ctx.framebuffer(color_attachments=self.color_targets,
                                        depth_attachment=self.depth.renderbuffer)

    def _upload(self, mesh: Any) -> _GpuMesh:
        interleaved = np.hstack([mesh.points, mesh.normals]).astype(np.float32)
        vbo = self.ctx.buffer(interleaved.tobytes())
        ibo = self.ctx.buffer(mesh.triangles.astype(np.uint32).tobytes())
        self.counters.bytes_uploaded += vbo.size + ibo.size
        vao = self.ctx.vertex_array(self.program, [(vbo, "3f 3f", "in_position", "in_normal")],
                                    index_buffer=ibo, index_element_size=4)
        depth_vao = None
        if self.depth_program is not None:
            depth_vao = self.ctx.vertex_array(self.depth_program, [(vbo, "3f 12x", "in_position")],
                                              index_buffer=ibo, index_element_size=4)
        return _GpuMesh(vao, [vbo, ibo], depth_vao)

    def frame_state(self, t: float) -> FrameState:
        """The frame at ``t``: every registered light evaluated once, with the script's overrides."""
        self._check_scene_unchanged()
        lights = self.registry.light_states(t)
        self.counters.light_evaluations += len(lights)
        return frame_state(self.scene, lights, t)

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

    def _sync_layout(self, state: FrameState) -> None:
        """Re-allocate the atlas when the lights with a shadow state, or their tiles, changed."""
        wanted = {}
        for light in state.lights:
            planned = self._planned.get(light.id)
            if light.shadow is None or (planned is None and not light.scripted):
                continue  # a scene light the plan leaves unshadowed (off on every frame, or past the limit)
            if light.scripted:
                wanted[light.id] = (light, uses_cube(light.values),
                                    int(self.settings.shadow_resolution or light.shadow.resolution))
            else:
                wanted[light.id] = (light, planned.cube, planned.resolution)
        if [(i, c, r) for i, (_, c, r) in wanted.items()] == [(i, s.cube, s.resolution) for i, s in self._layout.items()]:
            return
        layout, tile = {}, 0
        for light_id, (light, cube, resolution) in wanted.items():
            planned = self._planned.get(light_id)
            index, aov = (planned.index, planned.aov_channel) if planned is not None else (-1, -1)
            layout[light_id] = ShadowedLight(index, light.path, cube, resolution, tile, light.shadow.filter, aov)
            tile += 6 if cube else 1
        self._layout = layout
        self._allocate_atlas()

    def _allocate_atlas(self) -> None:
        """A fresh atlas for the layout's tiles; every map is drawn anew into it. With no tiles a
        16x16 placeholder keeps the compiled shadow code's samplers and block bound."""
        sizes = [s.resolution for s in self._layout.values() for _ in range(s.tiles)] or [16]
        side, _ = pack_tiles(sizes)
        budget = self.settings.shadow_budget_mib << 20
        if self.atlas is not None and side * side * BYTES_PER_TEXEL > budget:
            raise RenderError(f"the shadow maps scripts asked for need a {side}x{side} atlas, over the "
                              f"{self.settings.shadow_budget_mib} MiB shadow budget",
                              hint="lower their resolution (update_shadow) or raise shadow_budget_mib")
        if self.atlas is not None:
            self.atlas.release()
        self.atlas = ShadowAtlas(self.ctx, sizes, self.settings.shadow_slope_clamp)
        self._atlas_keys.clear()

    def work_for(self, t: float) -> FrameWork:
        """The plan's work for ``t``; times outside the planned frames are planned on the spot."""
        if t not in self._work:
            extra = make_plan(self.scene, [t], self._plan_settings, self.camera)
            self._work[t] = extra.frames[0]
        return self._work[t]

    def draw_shadows(self, work: FrameWork, state: FrameState) -> dict[int, light_block.ShadowSlot]:
        """Render the shadow tiles of the lights that cast this frame; their slots by light id."""
        slots: dict[int, light_block.ShadowSlot] = {}
        if self.atlas is None:
            return slots
        lights = {light.id: light for light in state.lights}
        boxes = None
        for light_id, shadowed in self._layout.items():
            light = lights[light_id]
            if not light.casts:
                continue
            if light.scripted:  # the plan's views are of the scene's light, not this one
                boxes = self._planner.instance_boxes(state) if boxes is None else boxes
                views, key = self._planner.light_work(light.values, shadowed.cube, shadowed.resolution, state, boxes)
            elif shadowed.index in work.views:
                views, key = work.views[shadowed.index], work.keys[shadowed.index]
            else:
                continue
            shadow = dataclass_replace(light.shadow, filter=self.settings.shadow_filter or light.shadow.filter)
            soft = light.emission.shadow_radius
            if light.kind == "distant":
                soft = float(np.tan(soft))
            # The map in the atlas is reused only when it was drawn for the same key, whatever
            # order frames are rendered in.
            fresh = not self.settings.shadow_reuse or self._atlas_keys.get(light_id) != key
            for face, view in enumerate(views):
                index = shadowed.first_tile + face
                self.atlas.set_tile(index, view, shadow, soft)
                if fresh:
                    self.atlas.render_tile(index, view, lambda vp: self.draw_casters(vp, state, shadow.shadow_link),
                                           shadow.bias)
                    self.counters.shadow_passes += 1
            if fresh:
                self._atlas_keys[light_id] = key
            else:
                self.counters.shadow_reuses += 1
            slots[light_id] = light_block.ShadowSlot(shadowed.first_tile, shadowed.cube, shadowed.aov_channel)
        self.atlas.upload()
        return slots

    def draw_casters(self, view_projection: np.ndarray, state: FrameState, shadow_link: Any) -> None:
        """The depth pass of one tile: every visible caster the light's ``shadow_link`` admits."""
        self.depth_program["u_light_view_projection"].write(view_projection.T.astype(np.float32).tobytes())
        for inst, data in zip(state.instances, self.scene.instances):
            if not inst.visible or not data.cast_shadows or not in_shadow_link(shadow_link, data.path):
                continue
            model = np.asarray(inst.transform, dtype=np.float64)
            det = float(np.linalg.det(model[:3, :3]))
            if det == 0.0 or not np.isfinite(det):
                continue  # zero scale: nothing there to cast, as in the main pass
            self.depth_program["u_model"].write(model.T.astype(np.float32).tobytes())
            self.meshes[data.mesh].depth_vao.render(moderngl.TRIANGLES)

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
        self._sync_layout(state)
        slots = self.draw_shadows(self.work_for(t), state)
        lights = [(light, slots.get(light.id, light_block.NO_SHADOW)) for light in state.lights
                  if light.enabled and light.visible]
        ambient = np.asarray(state.ambient, dtype=np.float64).copy()
        radiance_sh = np.zeros((25, 3))
        for light, _ in lights:
            if light.kind != DOME:
                continue
            source = self.registry.lights[light.id].source
            if needs_sh(source):
                radiance_sh += _pad(world_radiance_sh(light.values, source), 25)
            else:
                ambient += light.emission.rgb * light.diffuse
        if self.sh_ubo is not None:
            count = (self.sh_order + 1) ** 2
            data = shader_coefficients(sh.convolve_lambert(radiance_sh[:count])).tobytes()
            self.sh_ubo.write(data)
            self.sh_ubo.bind_to_uniform_block(2)
            self.counters.bytes_uploaded += len(data)
        if self.transfer_ubo is not None:
            block = np.zeros((9, 4), dtype=np.float32)
            block[:, :3] = radiance_sh[:9]
            self.transfer_ubo.write(block.tobytes())
            self.transfer_ubo.bind_to_uniform_block(3)
        # The plan's slots at least (the unrolled shadowed prefix reads them), more where scripts added shadows.
        slot_count = max(len(slots), int(self.plan.defines["SHADOWED_SLOTS"]))
        block = light_block.pack(lights, shadowed_slots=slot_count)
        self.light_ubo.write(block)
        self.counters.bytes_uploaded += len(block)
        self.light_ubo.bind_to_uniform_block(0)
        if self.atlas is not None:
            self.atlas.bind(self.program, 1, compare_unit=1, raw_unit=2)

        cam = evaluate(self.camera, t)
        w, h = self.settings.width, self.settings.height
        view = view_matrix(cam)
        near, far = fitted_clipping_range(cam, w / h, self._camera_boxes(state, view))
        self.view_projection = projection_matrix(cam, w / h, near, far) @ view  # GL's convention
        self.main_view_projection = self.depth.clip_matrix(self.view_projection)  # as the depth buffer needs
        prog = self.program
        prog["u_view_projection"].write(self.main_view_projection.T.astype(np.float32).tobytes())
        self._eye = np.asarray(cam.transform, dtype=np.float64)[:3, 3]
        prog["u_eye"].value = tuple(self._eye)
        if self.geometry_target:
            forward = -np.asarray(cam.transform, dtype=np.float64)[:3, 2]
            prog["u_view_forward"].value = tuple(forward / np.linalg.norm(forward))
        prog["u_ambient"].value = tuple(ambient)
        return state

    def draw_main(self, state: Any) -> None:
        """The main pass: every visible instance, lit by the light block (and shadow atlas)."""
        with self.main_pass_target():
            self._draw_instances(state)
        self.ctx.front_face = "ccw"
        self.counters.main_passes += 1
        self.counters.frames += 1

    @contextmanager
    def main_pass_target(self) -> Iterator[None]:
        """The main pass's framebuffer, cleared, with its depth state (anything drawn with
        ``main_view_projection`` inside lands as the main pass's own triangles would)."""
        self.fbo.use()
        k = self.settings.supersample
        self.fbo.viewport = (0, 0, self.settings.width * k, self.settings.height * k)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=self.depth.clear_value)
        with self.depth.state():
            yield

    def _draw_instances(self, state: Any) -> None:
        prog = self.program
        for index in self._front_to_back(state):
            inst, data = state.instances[index], self.scene.instances[index]
            uniforms = self._draw_uniforms(inst, state.materials[inst.material])
            if uniforms is None:
                continue  # zero scale: nothing to see
            det = uniforms.pop("det")
            for name, value in uniforms.items():
                prog[name].write(value)
            if inst.double_sided:
                self.ctx.disable(moderngl.CULL_FACE)
            else:
                self.ctx.enable(moderngl.CULL_FACE)
                self.ctx.front_face = "cw" if det < 0 else "ccw"
            transfer = self.transfer_vaos.get(index)
            if self.transfer_ubo is not None:
                prog["u_has_transfer"].value = transfer is not None
            (transfer[0] if transfer is not None else self.meshes[data.mesh].vao).render(moderngl.TRIANGLES)

    def _draw_uniforms(self, inst: Any, material: Any) -> dict[str, Any] | None:
        """The main pass's per-draw uniforms as bytes (and the transform's determinant), or None for a
        zero or non-finite scale. Kept from the last frame while the transform and material are the
        same: a static scene pays for the matrix inverse and the material terms once."""
        key = (np.asarray(inst.transform, dtype=np.float64).tobytes(), bool(inst.double_sided),
               tuple((name, value.tobytes() if isinstance(value, np.ndarray) else value)
                     for name, value in material.items()))
        cached = self._uniform_cache.get(key)
        if cached is None:
            model = np.asarray(inst.transform, dtype=np.float64)
            det = float(np.linalg.det(model[:3, :3]))
            if det == 0.0 or not np.isfinite(det):
                return None
            kd, ks, exponent = _material_terms(material)
            # Inverse transpose (column-major bytes of the inverse), scaled to stretch by at most 1:
            # the shader normalizes it anyway, and its test for normals that cancel out stays
            # meaningful at any scene scale.
            normal_matrix = np.linalg.inv(model[:3, :3])
            normal_matrix /= np.linalg.norm(normal_matrix, 2)
            cached = {"det": det, "u_model": _f4(model.T), "u_normal_matrix": _f4(normal_matrix),
                      "u_kd": _f4(kd), "u_ks": _f4(ks), "u_exponent": _f4(exponent),
                      "u_emissive": _f4(material.emissive_color),
                      "u_double_sided": np.int32(bool(inst.double_sided)).tobytes()}
            if len(self._uniform_cache) > 4 * len(self.scene.instances) + 64:
                self._uniform_cache.clear()  # animated scenes: keep memory flat
            self._uniform_cache[key] = cached
        return dict(cached)

    def _camera_boxes(self, state: Any, view: np.ndarray) -> list[tuple[tuple[np.ndarray, np.ndarray], np.ndarray]]:
        """Bounds and object-to-camera matrices of the instances the main pass draws."""
        boxes = []
        for inst, data in zip(state.instances, self.scene.instances):
            model = np.asarray(inst.transform, dtype=np.float64)
            det = float(np.linalg.det(model[:3, :3]))
            if inst.visible and det != 0.0 and np.isfinite(det):  # as draw_main skips
                boxes.append((self.scene.meshes[data.mesh].bounds, view @ model))
        return boxes

    def _front_to_back(self, state: Any) -> list[int]:
        """Visible instances nearest first (by their bounds' centre), so early depth testing skips
        the shading of what later, farther surfaces would have drawn underneath."""
        eye = self._eye
        order = []
        for index, inst in enumerate(state.instances):
            if inst.visible:
                lo, hi = self.scene.meshes[self.scene.instances[index].mesh].bounds
                m = np.asarray(inst.transform, dtype=np.float64)
                centre = m[:3, :3] @ ((lo + hi) / 2) + m[:3, 3]
                order.append((float(np.sum((centre - eye) ** 2)), index))
        return [index for _, index in sorted(order)]

    def read_back(self, half: bool = False) -> np.ndarray:
        """Float32 pixels of the main pass (RGBA, then shadow AOV channels), top row first.

        With ``half`` the GL converts to float16 as it reads (round to nearest even, as OpenEXR
        would): half the bytes to move, and no conversion left for the EXR writer, which shares the
        CPU with the rasterizer. Where a value does not fit in half (or is not finite) float32
        comes back instead, so that the caller can still write that frame as float. Supersampled
        frames are averaged in float, so they come back as float32 too.
        """
        k = self.settings.supersample
        if half and k == 1:
            pixels = self._read_layers("f2", np.float16)
            if int((pixels.view(np.uint16) & 0x7FFF).max(initial=0)) < _HALF_NONFINITE:
                return pixels
        pixels = self._read_layers("f4", np.float32)
        if k > 1:  # box filter of the k x k samples of each pixel
            h, w = pixels.shape[:2]
            pixels = pixels.reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
        return np.ascontiguousarray(pixels)

    def _read_layers(self, gl_dtype: str, dtype: type) -> np.ndarray:
        """Every colour target read as ``gl_dtype``, assembled into the output channels, top row first."""
        k = self.settings.supersample
        w, h = self.settings.width * k, self.settings.height * k
        layers = [np.frombuffer(self.fbo.read(components=4, dtype=gl_dtype, attachment=i), dtype=dtype)
                  .reshape(h, w, 4) for i in range(len(self.color_targets))]
        parts = [layers[0]]
        if self.shadow_targets:
            parts.append(np.concatenate(layers[1:1 + self.shadow_targets], axis=2)[:, :, :len(self.plan.shadowed)])
        if self.geometry_target:
            geometry = layers[-1]
            if "N" in self.settings.aovs:
                parts.append(geometry[:, :, :3])
            if "Z" in self.settings.aovs:
                parts.append(geometry[:, :, 3:4])
        return np.ascontiguousarray((np.concatenate(parts, axis=2) if len(parts) > 1 else parts[0])[::-1])

    def channel_names(self) -> list[str]:
        names = ["R", "G", "B", "A"]
        if self.shadow_targets:
            names += [f"shadow.{s.path.strip('/').replace('/', '_')}" for s in self.plan.shadowed]
        if self.geometry_target and "N" in self.settings.aovs:
            names += ["N.X", "N.Y", "N.Z"]
        if self.geometry_target and "Z" in self.settings.aovs:
            names += ["Z"]
        return names

    def metadata(self, t: float, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        cam = evaluate(self.camera, t)
        w, h = self.settings.width, self.settings.height
        view = view_matrix(cam)
        return {
            "worldToCamera": view,
            "worldToNDC": projection_matrix(cam, w / h) @ view,
            "luces:frame": float(t),
            "luces:scene": self.scene.source,
            "luces:sceneHash": scene_hash(self.scene.source),
            "luces:settings": self.settings_json(),
            "luces:version": __version__,
            "luces:glRenderer": self.gl_renderer,
            "luces:depth": self.depth.description,
            "luces:counters": json.dumps({"frame": getattr(self, "frame_counters", {}),
                                          "programs_compiled": self.registry.compiles,
                                          "sh_projections": self.counters.sh_projections,
                                          "sh_cache_hits": self.counters.sh_cache_hits}, sort_keys=True),
            **(extra or {}),
        }

    def settings_json(self) -> str:
        """The settings as the EXR metadata ``luces:settings`` holds them."""
        return json.dumps(asdict(self.settings), sort_keys=True)

    def release(self) -> None:
        for mesh in self.meshes:
            mesh.vao.release()
            for buf in mesh.buffers:
                buf.release()
        for mesh in self.meshes:
            if mesh.depth_vao is not None:
                mesh.depth_vao.release()
        self.fbo.release()
        self.depth.renderbuffer.release()
        for target in self.color_targets:
            target.release()
        self.light_ubo.release()
        if self.sh_ubo is not None:
            self.sh_ubo.release()
        for vao, vbo in self.transfer_vaos.values():
            vao.release()
            vbo.release()
        if self.transfer_ubo is not None:
            self.transfer_ubo.release()
        if self.atlas is not None:
            self.atlas.release()
        if self._owns_ctx:
            self.ctx.release()  # a context made here is this renderer's to free (about 70 MiB on llvmpipe)


def _light_fields(light: Light) -> tuple:
    """The light and every value it holds, to tell an edit of it (compared by identity)."""
    return (light, *(getattr(light, f.name) for f in fields(Light)),
            *(getattr(light.shadow, f.name) for f in fields(ShadowSettings)))


HALF_MAX = 65504.0
_HALF_NONFINITE = 0x7C00  # |bits| of a half float at or above this: inf or NaN


def _overflows_half(pixels: np.ndarray) -> bool:
    """Whether a frame holds finite values that half floats would turn into inf."""
    if pixels.max(initial=0.0) <= HALF_MAX and pixels.min(initial=0.0) >= -HALF_MAX:
        return False  # the usual frame, in two reductions; NaN or inf fail both tests and go on
    finite = pixels[np.isfinite(pixels)]
    return bool(finite.size and np.abs(finite).max() > HALF_MAX)


def _pad(coeffs: np.ndarray, count: int) -> np.ndarray:
    """SH coefficients extended with zeros (or cut) to ``count`` rows."""
    out = np.zeros((count, 3))
    n = min(count, len(coeffs))
    out[:n] = coeffs[:n]
    return out


def scene_hash(path: str) -> str:
    p = Path(path)
    if not p.is_file():
        return ""
    return hashlib.sha256(p.read_bytes()).hexdigest()[:16]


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


def render_sequence(scene: Scene, frames: list[float], output: str | None, settings: RenderSettings,
                    show_progress: bool = True, ctx: moderngl.Context | None = None,
                    on_frame: Callable[[float, np.ndarray], None] | None = None,
                    on_plan: Callable[[Plan], None] | None = None, overwrite: bool = False,
                    warn: Callable[[str], None] | None = None) -> RenderResult:
    """Render ``frames`` to EXRs named by the ``output`` pattern (or keep them in memory).

    Into a file sequence, the render holds the sequence's lock (renderer/io/sequence_lock.py),
    clears dead renders' temporary files and refuses to mix its frames with another render's
    unless ``overwrite`` (renderer/io/sequence.py); on every way out its own temporary files go.
    ``on_frame`` sees each frame's pixels as written: float16 for a half EXR, else float32.
    ``warn`` gets those one-line notes (default: the ``luces`` logger).
    """
    warn = warn or logging.getLogger("luces").warning
    if not frames:
        raise UsageError("no frames to render", hint="name frames with --frames, or give the scene a time range "
                                                     "whose end is not before its start")
    if output is None:
        return _render_frames(scene, frames, None, settings, show_progress, ctx, on_frame, on_plan, overwrite, warn)
    paths = output_paths(output, frames)
    for path in paths:
        check_frame_path(path)
    folder = Path(output).parent
    check_writable(folder)
    with SequenceLock(lock_path(output), warn):
        try:
            remove_dead_temps(folder, warn)
            return _render_frames(scene, frames, (output, paths), settings, show_progress, ctx, on_frame, on_plan,
                                  overwrite, warn)
        finally:
            remove_own_temps(folder)


def _render_frames(scene: Scene, frames: list[float], output: tuple[str, list[Path]] | None,
                   settings: RenderSettings, show_progress: bool, ctx: moderngl.Context | None,
                   on_frame: Callable[[float, np.ndarray], None] | None, on_plan: Callable[[Plan], None] | None,
                   overwrite: bool, warn: Callable[[str], None]) -> RenderResult:
    """The frame loop of ``render_sequence``; ``output`` is (pattern, one path per frame) or None."""
    start = time.perf_counter()
    renderer = Renderer(scene, settings, ctx, frames)
    result = RenderResult(gl_renderer=renderer.gl_renderer, setup_seconds=time.perf_counter() - start)
    writer = None
    try:
        if on_plan is not None:
            on_plan(renderer.plan)
        if output is not None:
            kind = FrameKind(settings.width, settings.height, frozenset(renderer.channel_names()),
                             json.loads(renderer.settings_json()))
            check_existing(output[0], output[1], kind, overwrite, warn)
            writer = BackgroundWriter()
        with progress("render", len(frames), enabled=show_progress) as bar:
            for i, t in enumerate(frames):
                t0 = time.perf_counter()
                pixels = renderer.frame(t, half=settings.half and writer is not None)
                if pixels.dtype != np.float16 and not np.isfinite(pixels[..., :4]).all():
                    raise _non_finite_frame(renderer, t, pixels)
                result.ms_per_frame.append((time.perf_counter() - t0) * 1e3)
                if writer is not None:
                    half = settings.half and (pixels.dtype == np.float16 or not _overflows_half(pixels))
                    if settings.half and not half:
                        result.float_frames.append(t)
                    writer.submit(output[1][i], pixels, renderer.channel_names(), renderer.metadata(t), half)
                    result.files.append(output[1][i])
                else:
                    result.frames[t] = pixels
                if on_frame is not None:
                    on_frame(t, pixels)
                bar.advance(f"frame {t:g}")
        if writer is not None:
            writer.close()
    except BaseException as exc:
        if writer is not None:  # frames already rendered are still written, unless interrupted
            writer.stop(keep_queued=not isinstance(exc, KeyboardInterrupt))
        raise
    finally:
        renderer.release()
    result.counters = renderer.counters
    result.wall_seconds = time.perf_counter() - start
    return result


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
