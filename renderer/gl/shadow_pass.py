"""The shadow pass: the atlas, which tiles belong to which light id, and the depth passes into them.

Tiles belong to light ids: the plan's layout to begin with; when a script creates, deletes or
resizes a shadow the atlas is re-allocated with the tiles the lights now need (a texture, not a
recompile; every map is redrawn once then). A light the scene animates uses the plan's
precomputed views and keys; a light a script changed gets its views and key computed on the spot,
from the same digest, so its map is redrawn exactly when what it depends on changed.
"""
from __future__ import annotations

from dataclasses import replace as dataclass_replace

import moderngl
import numpy as np

from ..errors import RenderError
from ..plan import FrameWork, Plan, PlanSettings, Planner, ShadowedLight
from ..scene import DISTANT, Camera, Scene, in_collection
from ..scene.camera import fitted_clipping_range, projection_matrix, view_matrix
from ..scene.frame import FrameState
from ..shadows.frusta import uses_cube
from ..shadows.settings import drawn_filter
from ..shadows.atlas import BYTES_PER_TEXEL, pack_tiles
from . import light_block
from .contact import ContactDepth
from .counters import Counters
from .geometry import SceneGeometry
from .shadows import ShadowAtlas, filter_code


class ShadowPass:
    """Owns the shadow atlas and draws the tiles of the lights that cast on a frame."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, plan: Plan, settings: PlanSettings, camera: Camera,
                 light_ids: list[int], depth_program: moderngl.Program, geometry: SceneGeometry,
                 counters: Counters, slope_clamp: bool = True,
                 instanced_program: moderngl.Program | None = None) -> None:
        """``light_ids``: the registry's id of each scene light; ``slope_clamp``: clamp the
        casters' slope offset where the GL can (renderer/gl/shadows.py); ``instanced_program``:
        the depth program's INSTANCED copy, which draws the instance groups."""
        self.ctx, self.scene, self.settings = ctx, scene, settings
        self.depth_program, self.geometry, self.counters = depth_program, geometry, counters
        self.slope_clamp, self.instanced_program = slope_clamp, instanced_program
        self.planner = Planner(scene, [], settings, camera)
        self.atlas: ShadowAtlas | None = None
        self.keys: dict[int, str] = {}  # light id -> key of the map now in its tiles
        # light id -> the plan's tiles for the scene lights it shadows; layout: the tiles now, by light id
        self.planned = {light_ids[s.index]: s for s in plan.shadowed}
        self.layout = dict(self.planned)
        self.contact = ContactDepth(ctx, (settings.width, settings.height)) if plan.variant.shadow_contact else None
        self._allocate_atlas()

    def sync_layout(self, state: FrameState) -> None:
        """Re-allocate the atlas when the lights with a shadow state, or their tiles, changed."""
        wanted = {}
        for light in state.lights:
            planned = self.planned.get(light.id)
            if light.shadow is None or (planned is None and not light.scripted):
                continue  # a scene light the plan leaves unshadowed (off on every frame, or past the limit)
            if light.scripted:
                # a scripted light keeps the plan's cascades (and the size it chose, unless the
                # script set another); a new shadow has one map
                resolution = int(self.settings.shadow_resolution or light.shadow.resolution)
                keeps = planned is not None and light.kind == DISTANT
                if keeps and light.shadow.resolution == self.scene.lights[planned.index].shadow.resolution:
                    resolution = planned.resolution
                wanted[light.id] = (light, uses_cube(light), resolution, planned.cascades if keeps else 1,
                                    planned.view_fitted if keeps else False)
            else:
                wanted[light.id] = (light, planned.cube, planned.resolution, planned.cascades, planned.view_fitted)
        if [(i, *w[1:]) for i, w in wanted.items()] == \
                [(i, s.cube, s.resolution, s.cascades, s.view_fitted) for i, s in self.layout.items()]:
            return
        layout, tile = {}, 0
        for light_id, (light, cube, resolution, cascades, fitted) in wanted.items():
            planned = self.planned.get(light_id)
            index, aov = (planned.index, planned.aov_channel) if planned is not None else (-1, -1)
            layout[light_id] = ShadowedLight(index, light.path, cube, resolution, tile,
                                             drawn_filter(light, self.settings), aov, cascades, fitted)
            tile += 6 if cube else cascades
        self.layout = layout
        self._allocate_atlas()

    def _allocate_atlas(self) -> None:
        """A fresh atlas for the layout's tiles; every map is drawn anew into it. With no tiles a
        16x16 placeholder keeps the compiled shadow code's samplers and block bound."""
        sizes = [s.resolution for s in self.layout.values() for _ in range(s.tiles)] or [16]
        width, height, _ = pack_tiles(sizes)
        budget = self.settings.shadow_budget_bytes
        if self.atlas is not None and width * height * BYTES_PER_TEXEL > budget:
            raise RenderError(f"the shadow maps scripts asked for need a {width}x{height} atlas, over the "
                              f"{budget >> 20} MiB shadow budget",
                              hint="lower their resolution (update_shadow) or raise shadow_budget_mib")
        if self.atlas is not None:
            self.atlas.release()
        self.atlas = ShadowAtlas(self.ctx, sizes, self.slope_clamp)
        self.atlas.contact = self.contact
        self.keys.clear()

    def draw_shadows(self, work: FrameWork, state: FrameState) -> dict[int, light_block.ShadowSlot]:
        """Render the shadow tiles of the lights that cast this frame; their slots by light id."""
        slots: dict[int, light_block.ShadowSlot] = {}
        lights = {light.id: light for light in state.lights}
        if any(s.cascades > 1 for s in self.layout.values()):
            self.atlas.view_plane = self.planner.frustum(state).depth_plane
        boxes = None
        for light_id, shadowed in self.layout.items():
            light = lights[light_id]
            if not light.casts:
                continue
            if light.scripted:  # the plan's views are of the scene's light, not this one
                boxes = self.planner.instance_boxes(state) if boxes is None else boxes
                views, key = self.planner.light_work(light, shadowed.cube, shadowed.resolution, state, boxes,
                                                     shadowed.cascades, shadowed.view_fitted)
            elif shadowed.index in work.views:
                views, key = work.views[shadowed.index], work.keys[shadowed.index]
            else:
                continue
            shadow = dataclass_replace(light.shadow, filter=drawn_filter(light, self.settings))
            soft = light.emission.shadow_radius
            if light.kind == "distant":
                soft = float(np.tan(soft))
            # The map in the atlas is reused only when it was drawn for the same key, whatever
            # order frames are rendered in.
            fresh = not self.settings.shadow_reuse or self.keys.get(light_id) != key
            first_texel = views[0].texel_world if shadowed.cascades > 1 else None
            for face, view in enumerate(views):
                index = shadowed.first_tile + face
                self.atlas.set_tile(index, view, shadow, soft, first_texel)
                if fresh:
                    self.atlas.render_tile(index, view, lambda vp: self.draw_casters(vp, state, shadow.shadow_link),
                                           shadow.bias)
                    self.counters.shadow_passes += 1
            if fresh:
                self.keys[light_id] = key
            else:
                self.counters.shadow_reuses += 1
            slots[light_id] = light_block.ShadowSlot(shadowed.first_tile, shadowed.cube, shadowed.aov_channel,
                                                     filter_code(shadow))
        self.atlas.upload()
        if self.contact is not None:
            self.contact.draw(self.camera_view_projection(state), lambda vp: self.draw_casters(vp, state, None))
        return slots

    def camera_view_projection(self, state: FrameState) -> np.ndarray:
        """The main camera's world -> clip, its clipping range fitted to the casters it sees."""
        cam = state.camera(self.planner.camera.path)
        aspect = self.settings.width / self.settings.height
        view = view_matrix(cam)
        boxes = [(self.scene.meshes[data.mesh].bounds, view @ inst.transform)
                 for inst, data in zip(state.instances, self.scene.instances)
                 if inst.visible and data.cast_shadows and np.linalg.det(inst.transform[:3, :3]) != 0.0]
        near, far = fitted_clipping_range(cam, aspect, boxes)
        return projection_matrix(cam, aspect, near, far) @ view

    def draw_casters(self, view_projection: np.ndarray, state: FrameState,
                     shadow_link: tuple[tuple[str, ...], tuple[str, ...], bool] | None) -> None:
        """The depth pass of one tile: every visible caster the light's ``shadow_link`` admits, an
        instance group in one call where the link admits all of its members."""
        matrix = view_projection.T.astype(np.float32).tobytes()
        self.depth_program["u_light_view_projection"].write(matrix)
        together: set[int] = set()
        for batch in self.geometry.batches(state, self.counters) if self.instanced_program is not None else ():
            data = self.scene.instances[batch.members[0]]
            if not data.cast_shadows or not all(in_collection(shadow_link, self.scene.instances[i].path)
                                                for i in batch.members):
                continue  # drawn one by one below, as far as the link admits them
            together.update(batch.members)
            self.instanced_program["u_light_view_projection"].write(matrix)
            self.geometry.instanced_vao(batch, self.instanced_program, depth=True).render(
                moderngl.TRIANGLES, instances=len(batch.members))
            self.counters.draw_calls += 1
            self.counters.instanced_draws += 1
            self.counters.instances_drawn += len(batch.members)
        for index, (inst, data) in enumerate(zip(state.instances, self.scene.instances)):
            if index in together or not inst.visible or not data.cast_shadows \
                    or not in_collection(shadow_link, data.path):
                continue
            model = inst.transform
            det = float(np.linalg.det(model[:3, :3]))
            if det == 0.0 or not np.isfinite(det):
                continue  # zero scale: nothing there to cast, as in the main pass
            self.depth_program["u_model"].write(model.T.astype(np.float32).tobytes())
            self.geometry.depth_vao(index).render(moderngl.TRIANGLES)
            self.counters.draw_calls += 1

    def release(self) -> None:
        if self.atlas is not None:
            self.atlas.release()
        if self.contact is not None:
            self.contact.release()
