"""The main pass: the surface program, its blocks and uniforms, the draw order, and the
framebuffer (colour targets and depth) it draws into.

The light block's header carries the shadowed-slot count, so a shadow a script adds needs no
recompile here. Per-draw uniforms are kept while an instance's transform and material stay the
same, so a static scene pays for the matrix inverse and the material terms once.

Each material draws with the program of its surface model (the registry's: the built-in one, or
the user's file its scene binds); the frame's values go to every program the frame uses. An
instance group (renderer/gl/geometry.py) draws with the INSTANCED copy of that program, in one
call per part of its mesh, its material's uniforms from its first member.
"""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import fields
from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from ..lighting import ies, sh
from ..lighting.environment import needs_sh, shader_coefficients, world_radiance_sh
from ..errors import RenderError
from ..plan import Variant
from ..limits import MAX_LIGHTS
from ..scene import IesSettings, Scene
from ..scene.camera import fitted_clipping_range, projection_matrix, view_matrix
from ..scene.frame import CameraState, FrameState, InstanceState, LightState, MaterialState
from ..scene.model import CHANNELS, TEXTURED_INPUTS, WRAPS
from ..plan.textures import plan_textures
from ..scene.shading import surface_terms
from .counters import Counters
from .depth import MainDepth
from .geometry import InstanceBatch, SceneGeometry
from .context import renderer_string
from .light_block import ShadowSlot, block_size, unlinked_mask
from .msaa import Msaa
from .registry import ShaderRegistry, UniformData
from .shadows import ShadowAtlas
from .textures import TextureCache

if TYPE_CHECKING:
    from ..frame_loop import RenderSettings

# Uniform block bindings of shaders/surface.*
LIGHT_BINDING, SHADOW_BINDING, SH_BINDING, TRANSFER_BINDING = 0, 1, 2, 3
# Texture units: the shadow atlas has 1 (compare) and 2 (raw depths), the contact-shadow depth 3
# (renderer/gl/contact.py); material textures (one unit per slot of shaders/include/textures.glsl)
# 4..11; the IES profile tables 12 (shaders/include/ies.glsl); user textures start after them.
FIRST_MATERIAL_TEXTURE_UNIT = 4
TEXTURE_SLOTS = tuple(TEXTURED_INPUTS)  # slot k of shaders/include/textures.glsl: its input
IES_TEXTURE_UNIT = FIRST_MATERIAL_TEXTURE_UNIT + len(TEXTURE_SLOTS)
FIRST_USER_TEXTURE_UNIT = IES_TEXTURE_UNIT + 1


def _f4(value: Any) -> bytes:
    """float32 bytes, as the GL reads uniforms."""
    with np.errstate(over="ignore"):  # beyond float32 is inf, as the GL would read it (the frame check names it)
        return np.asarray(value, dtype=np.float32).tobytes()


def _pad(coeffs: np.ndarray, count: int) -> np.ndarray:
    """SH coefficients extended with zeros (or cut) to ``count`` rows."""
    out = np.zeros((count, 3))
    n = min(count, len(coeffs))
    out[:n] = coeffs[:n]
    return out


class MainPass:
    """Draws every visible instance, lit by the light block (and the shadow atlas and SH blocks
    where the variant has them), into its own framebuffer; with MSAA, its coverage pass follows and
    the resolve (renderer/gl/msaa.py) writes ``output_fbo``."""

    def __init__(self, ctx: moderngl.Context, registry: ShaderRegistry, variant: Variant, scene: Scene,
                 geometry: SceneGeometry, settings: RenderSettings, counters: Counters) -> None:
        self.ctx, self.registry, self.variant, self.scene = ctx, registry, variant, scene
        self.geometry, self.settings, self.counters = geometry, settings, counters
        self.defines = variant.defines()
        self._uniform_cache: dict[tuple, dict[str, Any]] = {}
        levels = plan_textures(scene, settings.texture_budget_mib << 20).levels if variant.textures else {}
        self.textures = TextureCache(ctx, counters, levels, settings.texture_anisotropy)
        self._texture_uniforms: dict[int, dict[str, bytes]] = {}
        self._frame_values: dict[str, Any] = {}  # this frame's uniforms, written to each program it uses
        self._atlas: ShadowAtlas | None = None
        self._time = 0.0
        self._light_textures = 0
        self._slots: list[tuple[LightState | None, ShadowSlot]] = []
        self._link_masks: dict[str, bytes] = {}  # this frame's u_unlinked by instance path (LIGHT_LINKING)
        self.light_ubo = ctx.buffer(reserve=block_size())
        self.ies_tables, self._ies_layers = self._ies_tables(scene) if variant.light_ies else (None, {})
        self.sh_ubo: moderngl.Buffer | None = None
        if variant.sh_order is not None:
            self.sh_ubo = ctx.buffer(reserve=16 * (variant.sh_order + 1) ** 2)
        self.transfer_ubo: moderngl.Buffer | None = None
        if variant.sh_shadowed:
            self.transfer_ubo = ctx.buffer(reserve=16 * 9)
        self.program = self.program_for(None)  # the built-in model's: every scene compiles it
        w, h = settings.width * settings.supersample, settings.height * settings.supersample
        limit = ctx.info["GL_MAX_RENDERBUFFER_SIZE"]
        if max(w, h) > limit:
            raise RenderError(f"{w}x{h} exceeds this GL's renderbuffer limit {limit}", hint="render smaller")
        self.depth = MainDepth(ctx, (w, h), settings.reversed_depth)
        self.msaa: Msaa | None = None
        if settings.msaa > 1:  # the variant has the geometry target then: the resolve matches against it
            self.msaa = Msaa(ctx, registry.program, (w, h), settings.msaa, variant.color_targets,
                             settings.msaa_filter, settings.reversed_depth, renderer_string(ctx))
            self.color_targets = self.msaa.shaded
        else:
            self.color_targets = [ctx.renderbuffer((w, h), 4, dtype="f4") for _ in range(variant.color_targets)]
        self.fbo = ctx.framebuffer(color_attachments=self.color_targets, depth_attachment=self.depth.renderbuffer)
        # what frame output reads: the drawn targets, or MSAA's resolved ones
        self.output_fbo = self.fbo if self.msaa is None else self.msaa.resolved_fbo
        self.view_projection = self.main_view_projection = np.eye(4)
        self.eye = np.zeros(3)

    def program_for(self, material: int | None, instanced: bool = False) -> moderngl.Program:
        """The program ``material`` draws with (its blocks bound); None: the built-in model's;
        ``instanced``: its INSTANCED copy, which instance groups draw with."""
        program = self.registry.main_program(self.defines | ({"INSTANCED": ""} if instanced else {}), material)
        program["LightBlock"].binding = LIGHT_BINDING
        for name, binding in (("ShadowBlock", SHADOW_BINDING), ("SHBlock", SH_BINDING),
                              ("SHRadianceBlock", TRANSFER_BINDING)):
            if name in program:
                program[name].binding = binding
        return program

    def _ies_tables(self, scene: Scene) -> tuple[moderngl.TextureArray, dict[IesSettings, int]]:
        """The LIGHT_IES texture array: layer 0 all ones (no profile), then one layer per distinct
        profile, angle scale and normalize of the scene's lights (renderer/lighting/ies.py)."""
        layers = {s: k + 1 for k, s in enumerate(dict.fromkeys(light.ies for light in scene.lights if light.ies))}
        tables = [np.ones((len(ies.V_GRID), len(ies.H_GRID)), np.float32)] + [s.table() for s in layers]
        data = np.stack(tables).astype(np.float32)
        texture = self.ctx.texture_array((data.shape[2], data.shape[1], data.shape[0]), 1, data.tobytes(), dtype="f4")
        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)  # read with texelFetch: exact bilinear weights
        self.counters.bytes_uploaded += data.nbytes
        return texture, layers

    # -- per frame, before drawing ---------------------------------------------------------------
    @property
    def slots(self) -> list[tuple[LightState | None, ShadowSlot]]:
        """This frame's light-block slots in order (None: an inert shadowed slot), as uploaded."""
        return list(self._slots)

    def upload_lights(self, block: bytes, slots: list[tuple[LightState | None, ShadowSlot]]) -> None:
        """This frame's light block (renderer/gl/light_block.py's bytes) and the lights in its
        ``slots``, which the light-linking masks and the IES frames of this frame's draws follow."""
        self._slots = slots
        self._link_masks.clear()
        self.light_ubo.write(block)
        self.counters.bytes_uploaded += len(block)
        self.light_ubo.bind_to_uniform_block(LIGHT_BINDING)
        if self.ies_tables is not None:
            frames = np.zeros((MAX_LIGHTS, 4))
            for i, (light, _) in enumerate(slots):
                if light is not None and light.ies is not None:
                    if light.ies not in self._ies_layers:
                        raise RenderError(f"{light.path}: its IES profile is not one the scene's lights had at "
                                          "the first frame", hint="give a light its profile in the scene file")
                    frames[i] = (*ies.light_frame(light.transform)[1], self._ies_layers[light.ies])
            self._frame_values["u_ies_frames"] = _f4(frames)

    def upload_environment(self, ambient: np.ndarray, domes: list[LightState]) -> None:
        """The ambient term and the SH blocks from this frame's dome lights: a dome with an
        environment adds its radiance SH, one without adds to ambient."""
        ambient = np.asarray(ambient, dtype=np.float64).copy()
        radiance_sh = np.zeros((25, 3))
        for light in domes:
            if needs_sh(light):
                radiance_sh += _pad(world_radiance_sh(light), 25)
            else:
                ambient += light.emission.rgb * light.diffuse
        if self.sh_ubo is not None:
            count = (self.variant.sh_order + 1) ** 2
            data = shader_coefficients(sh.convolve_lambert(radiance_sh[:count])).tobytes()
            self.sh_ubo.write(data)
            self.sh_ubo.bind_to_uniform_block(SH_BINDING)
            self.counters.bytes_uploaded += len(data)
        if self.transfer_ubo is not None:
            block = np.zeros((9, 4), dtype=np.float32)
            block[:, :3] = radiance_sh[:9]
            self.transfer_ubo.write(block.tobytes())
            self.transfer_ubo.bind_to_uniform_block(TRANSFER_BINDING)
        self._frame_values["u_ambient"] = _f4(ambient)

    def bind_atlas(self, atlas: ShadowAtlas) -> None:
        self._atlas = atlas

    def set_camera(self, cam: CameraState, state: FrameState) -> None:
        """The camera ``cam``, its clipping range fitted to what this frame draws."""
        w, h = self.settings.width, self.settings.height
        view = view_matrix(cam)
        near, far = fitted_clipping_range(cam, w / h, self._camera_boxes(state, view))
        self.view_projection = projection_matrix(cam, w / h, near, far) @ view  # GL's convention
        self.main_view_projection = self.depth.clip_matrix(self.view_projection)  # as the depth buffer needs
        self._frame_values["u_view_projection"] = _f4(self.main_view_projection.T)
        self.eye = cam.transform[:3, 3]
        self._frame_values["u_eye"] = _f4(self.eye)
        self._frame_values["u_exposure_scale"] = _f4(cam.exposure_scale(self.settings.exposure))
        self._time = state.time
        if self.variant.geometry_aov:
            forward = -cam.transform[:3, 2]
            self._frame_values["u_view_forward"] = _f4(forward / np.linalg.norm(forward))

    def _camera_boxes(self, state: FrameState, view: np.ndarray) -> list[tuple[tuple[np.ndarray, np.ndarray], np.ndarray]]:
        """Bounds and object-to-camera matrices of the instances the main pass draws; an instance
        group's batch is one camera-space box around its members (a looser fit, one box not thousands)."""
        boxes = []
        batches = self.geometry.batches(state, self.counters)
        together = self.geometry.together
        for index, (inst, data) in enumerate(zip(state.instances, self.scene.instances)):
            if index in together:
                continue
            model = inst.transform
            det = float(np.linalg.det(model[:3, :3]))
            if inst.visible and det != 0.0 and np.isfinite(det):  # as draw skips
                boxes.append((self.scene.meshes[data.mesh].bounds, view @ model))
        for batch in batches:
            lo, hi = self.scene.meshes[self.scene.instances[batch.members[0]].mesh].bounds
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            to_camera = view @ batch.transforms
            points = corners @ to_camera[:, :3, :3].transpose(0, 2, 1) + to_camera[:, None, :3, 3]
            boxes.append(((points.min(axis=(0, 1)), points.max(axis=(0, 1))), np.eye(4)))
        return boxes

    # -- drawing -----------------------------------------------------------------------------------
    def draw(self, state: FrameState) -> None:
        """Every visible instance, nearest first, into the cleared framebuffer."""
        with self.target():
            self._draw_instances(state)
        if self.msaa is not None:
            self.msaa.draw_coverage(self.view_projection, lambda clip: self._draw_coverage(state, clip))
            self.msaa.run()
        self.ctx.front_face = "ccw"
        self.counters.main_passes += 1

    @contextmanager
    def target(self) -> Iterator[None]:
        """The framebuffer, cleared, with its depth state (anything drawn with
        ``main_view_projection`` inside lands as the main pass's own triangles would)."""
        self.fbo.use()
        k = self.settings.supersample
        self.fbo.viewport = (0, 0, self.settings.width * k, self.settings.height * k)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=self.depth.clear_value)
        with self.depth.state():
            yield

    def instanced_materials(self) -> set[int]:
        """The materials the instance groups draw with (their INSTANCED programs are compiled)."""
        out: set[int] = set()
        for members in self.geometry.groups:
            if members:
                data = self.scene.instances[members[0]]
                out.update(data.part_materials if self.scene.meshes[data.mesh].parts else (data.material,))
        return out

    def _draw_instances(self, state: FrameState) -> None:
        programs: dict[tuple[int, bool], moderngl.Program] = {}
        lights = self.registry.frame_uniforms(self._time)
        for item in self._front_to_back(state):
            batch = item if isinstance(item, InstanceBatch) else None
            index = item if batch is None else batch.members[0]
            inst = state.instances[index]
            for material, first, count in self._parts(index, inst):
                uniforms = self._draw_uniforms(inst, state.materials[material])
                if uniforms is None:
                    break  # zero scale: nothing to see
                prog = programs.get((material, batch is not None))
                if prog is None:
                    prog = programs[material, batch is not None] = self._start_program(material, lights,
                                                                                       batch is not None)
                det = uniforms.pop("det")
                for name, value in uniforms.items():
                    if name in prog:  # the GLSL compiler drops what a surface model does not read
                        prog[name].write(value)
                if self.variant.textures:
                    self._bind_material_textures(prog, material)
                if self.variant.light_linking:
                    prog["u_unlinked"].write(self._link_mask(inst.path))
                self._write_user_uniforms(prog, self.registry.material_uniforms(material, self._time),
                                          FIRST_USER_TEXTURE_UNIT + self._light_textures)
                self._cull(inst, det)
                if batch is None:
                    vao, has_transfer = self.geometry.main_vao(index, prog)
                else:
                    vao, has_transfer = self.geometry.instanced_vao(batch, prog), False
                if self.transfer_ubo is not None:
                    prog["u_has_transfer"].value = has_transfer
                instances = 1 if batch is None else len(batch.members)
                vao.render(moderngl.TRIANGLES, vertices=3 * count, first=3 * first, instances=instances)
                self.counters.draw_calls += 1
                if batch is not None:
                    self.counters.instanced_draws += 1
                    self.counters.instances_drawn += instances

    def _draw_coverage(self, state: FrameState, clip: np.ndarray) -> None:
        """Every visible instance, nearest first, with the MSAA coverage program (shaders/coverage.*)
        for the clip matrix ``clip``: the main pass's triangles, culled alike, whole meshes."""
        programs: dict[bool, moderngl.Program] = {}
        for item in self._front_to_back(state):
            batch = item if isinstance(item, InstanceBatch) else None
            index = item if batch is None else batch.members[0]
            inst = state.instances[index]
            uniforms = self._model_uniforms(inst)
            if uniforms is None:
                continue  # zero scale: nothing to see
            prog = programs.get(batch is not None)
            if prog is None:
                prog = programs[batch is not None] = self.registry.program("coverage", {"INSTANCED": ""} if batch else {})
                prog["u_view_projection"].write(_f4(clip.T))
                for name in ("u_eye", "u_view_forward"):
                    prog[name].write(self._frame_values[name])
            for name in ("u_model", "u_normal_matrix", "u_double_sided"):
                if name in prog:  # an instanced draw takes its matrices from the instance buffer
                    prog[name].write(uniforms[name])
            self._cull(inst, uniforms["det"])
            if batch is None:
                self.geometry.main_vao(index, prog)[0].render(moderngl.TRIANGLES)
            else:
                self.geometry.instanced_vao(batch, prog).render(moderngl.TRIANGLES, instances=len(batch.members))

    def _cull(self, inst: InstanceState, det: float) -> None:
        """Back faces culled, unless the instance is double-sided; a mirroring transform's front turned."""
        if inst.double_sided:
            self.ctx.disable(moderngl.CULL_FACE)
        else:
            self.ctx.enable(moderngl.CULL_FACE)
            self.ctx.front_face = "cw" if det < 0 else "ccw"  # a batch's members: all > 0

    def _link_mask(self, path: str) -> bytes:
        """The instance's ``u_unlinked``: the light slots whose collection:lightLink leaves it out."""
        mask = self._link_masks.get(path)
        if mask is None:
            mask = self._link_masks[path] = unlinked_mask(self._slots, path).tobytes()
        return mask

    def _parts(self, index: int, inst: InstanceState) -> list[tuple[int, int, int]]:
        """(material, first triangle, triangles) to draw instance ``index`` with: the whole mesh,
        or (GeomSubsets) each part as one range of the index buffer with its own material."""
        data = self.scene.instances[index]
        mesh = self.scene.meshes[data.mesh]
        if not mesh.parts:
            return [(inst.material, 0, len(mesh.triangles))]
        return [(material, first, count) for (first, count), material in zip(mesh.parts, data.part_materials)
                if count]

    def _start_program(self, material: int, lights: UniformData, instanced: bool) -> moderngl.Program:
        """The material's program (or its INSTANCED copy) with this frame's values, the atlas and
        the lights' user uniforms."""
        prog = self.program_for(material, instanced)
        for name, value in self._frame_values.items():
            if name in prog:
                prog[name].write(value)
        if self._atlas is not None:
            self._atlas.bind(prog, SHADOW_BINDING, compare_unit=1, raw_unit=2)
        if self.ies_tables is not None and "u_ies_tables" in prog:  # not read where user light models replace all
            self.ies_tables.use(IES_TEXTURE_UNIT)
            prog["u_ies_tables"].value = IES_TEXTURE_UNIT
        self._light_textures = self._write_user_uniforms(prog, lights, FIRST_USER_TEXTURE_UNIT)
        return prog

    def _bind_material_textures(self, prog: moderngl.Program, material: int) -> None:
        """The material's textures on their slots' units and their sampling parameters (the
        TEXTURES variant; slots without a texture are marked off)."""
        textures = self.scene.materials[material].textures
        for k, name in enumerate(TEXTURE_SLOTS):
            texture = textures.get(name)
            sampler = f"u_texture_{name}"
            if sampler in prog:  # every slot's sampler on its own unit, used or not: no unit holds two types
                prog[sampler].value = FIRST_MATERIAL_TEXTURE_UNIT + k
                if texture is not None:
                    self.textures.material(texture.image, texture.where).use(FIRST_MATERIAL_TEXTURE_UNIT + k)
        values = self._texture_uniforms.get(material)
        if values is None:
            mode, st_s, st_t = np.zeros((8, 4), np.int32), np.zeros((8, 4)), np.zeros((8, 4))
            scale, bias = np.ones((8, 4)), np.zeros((8, 4))
            for k, name in enumerate(TEXTURE_SLOTS):
                texture = textures.get(name)
                st_s[k], st_t[k] = (1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0)
                if texture is None:
                    continue
                cols, rows = texture.image.udim_grid
                mode[k] = (1, CHANNELS.index(texture.channel), WRAPS.index(texture.wrap[0]),
                           WRAPS.index(texture.wrap[1]))
                st_s[k], st_t[k] = (*texture.st_transform[0], cols), (*texture.st_transform[1], rows)
                scale[k], bias[k] = texture.scale, texture.bias
            values = self._texture_uniforms[material] = {
                "u_tex_mode": mode.tobytes(), "u_tex_st_s": _f4(st_s), "u_tex_st_t": _f4(st_t),
                "u_tex_scale": _f4(scale), "u_tex_bias": _f4(bias)}
        for name, data in values.items():
            if name in prog:  # the compiler may keep only the slots up to the last one it reads
                prog[name].write(data[: 16 * prog[name].array_length])

    def _write_user_uniforms(self, prog: moderngl.Program, values: UniformData, first_unit: int) -> int:
        """User-shader uniforms into ``prog``: numbers as float32 (or int32 for ints and bools,
        as the GL reads them), textures bound to units from ``first_unit``; returns the units used."""
        unit = first_unit
        for name, value in values.items():
            if name not in prog:
                continue  # optimised away: warned about when the program was checked
            uniform = prog[name]
            if isinstance(value, np.ndarray):
                integer = uniform.fmt.endswith("i") or uniform.fmt.endswith("u")
                data = value.astype(np.int32 if integer else np.float32)
                uniform.write(data[: uniform.array_length * uniform.dimension].tobytes())
            else:
                self.textures.get(value, name).use(unit)
                uniform.value = unit
                unit += 1
        return unit - first_unit

    def _front_to_back(self, state: FrameState) -> list[int | InstanceBatch]:
        """Visible instances nearest first (by their bounds' centre), so early depth testing skips
        the shading of what later, farther surfaces would have drawn underneath; an instance
        group's batch (renderer/gl/geometry.py) goes where its nearest member would."""
        order: list[tuple[float, int, int | InstanceBatch]] = []
        batches = self.geometry.batches(state, self.counters)
        together = self.geometry.together
        for index, inst in enumerate(state.instances):
            if inst.visible and index not in together:
                lo, hi = self.scene.meshes[self.scene.instances[index].mesh].bounds
                m = inst.transform
                centre = m[:3, :3] @ ((lo + hi) / 2) + m[:3, 3]
                order.append((float(np.sum((centre - self.eye) ** 2)), index, index))
        for batch in batches:
            lo, hi = self.scene.meshes[self.scene.instances[batch.members[0]].mesh].bounds
            m = batch.transforms
            centres = m[:, :3, :3] @ ((lo + hi) / 2) + m[:, :3, 3]
            order.append((float(np.min(np.sum((centres - self.eye) ** 2, axis=1))), batch.members[0], batch))
        return [item for _, _, item in sorted(order, key=lambda entry: entry[:2])]

    def _draw_uniforms(self, inst: InstanceState, material: MaterialState) -> dict[str, Any] | None:
        """The per-draw uniforms as bytes (and the transform's determinant), or None for a zero or
        non-finite scale; kept from the last frame while the transform and material are the same."""
        key = (inst.transform.tobytes(), inst.double_sided,
               tuple(value.tobytes() if isinstance(value, np.ndarray) else value
                     for value in (getattr(material, f.name) for f in fields(material))))
        cached = self._uniform_cache.get(key)
        if cached is None:
            model_uniforms = self._model_uniforms(inst)
            if model_uniforms is None:
                return None
            kd, ks, exponent = surface_terms(material)
            cached = {**model_uniforms, "u_kd": _f4(kd), "u_ks": _f4(ks), "u_exponent": _f4(exponent),
                      "u_roughness": _f4(material.roughness),
                      "u_emissive": _f4(material.emissive_color),
                      "u_diffuse_color": _f4(material.diffuse_color), "u_specular_color": _f4(material.specular_color),
                      "u_metallic": _f4(material.metallic),
                      "u_specular_workflow": np.int32(material.use_specular_workflow).tobytes()}
            if len(self._uniform_cache) > 4 * len(self.scene.instances) + 64:
                self._uniform_cache.clear()  # animated scenes: keep memory flat
            self._uniform_cache[key] = cached
        return dict(cached)

    @staticmethod
    def _model_uniforms(inst: InstanceState) -> dict[str, Any] | None:
        """The transform's uniforms (and determinant), or None for a zero or non-finite scale."""
        model = inst.transform
        det = float(np.linalg.det(model[:3, :3]))
        if det == 0.0 or not np.isfinite(det):
            return None
        # Inverse transpose (column-major bytes of the inverse), scaled to stretch by at most 1:
        # the shader normalizes it anyway, and its test for normals that cancel out stays
        # meaningful at any scene scale.
        normal_matrix = np.linalg.inv(model[:3, :3])
        normal_matrix /= np.linalg.norm(normal_matrix, 2)
        return {"det": det, "u_model": _f4(model.T), "u_normal_matrix": _f4(normal_matrix),
                "u_double_sided": np.int32(inst.double_sided).tobytes()}

    def release(self) -> None:
        self.fbo.release()
        if self.msaa is not None:
            self.msaa.release()
        else:
            for target in self.color_targets:
                target.release()
        self.depth.renderbuffer.release()
        self.textures.release()
        if self.ies_tables is not None:
            self.ies_tables.release()
        for ubo in (self.light_ubo, self.sh_ubo, self.transfer_ubo):
            if ubo is not None:
                ubo.release()
