"""The render plan: what this scene needs, decided once over the whole frame range, before any GL.

It is how Luces leaves out what a scene does not use: the shader variant (renderer/plan/variant.py),
which lights cast shadows, which shadow maps must be re-rendered on each frame and which are
reused, and how much GPU memory all of it takes. ``luces inspect`` prints it (report.py); the
renderer follows it and its counters are checked against it in tests.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import SceneError
from ..blocks import LIGHT_BLOCK
from ..lighting.environment import needs_sh
from ..limits import MAX_LIGHTS, MAX_SHADOW_RESOLUTION, MAX_SHADOW_TILES
from ..scene import DISTANT, DOME, PHONG, Camera, Scene, in_collection
from ..scene.camera import projection_matrix, view_matrix
from ..scene.frame import FrameState, LightState, frame_state
from ..shadows.atlas import BYTES_PER_TEXEL, DEFAULT_BUDGET_BYTES, pack_tiles
from ..shadows.frusta import (CascadeFit, ShadowView, ViewFrustum, box_in_frustum, camera_frustum, cascade_views,
                              choose_layout, clip_slice_boxes, cube_margin, cube_views, distant_view, spot_view,
                              union_box, uses_cube, world_box)
from ..shadows.settings import FILTERS, drawn_filter, validate_settings
from ..usershaders.contract import SHADOW_FILTER
from .antialiasing import antialiasing_report, target_bytes
from .textures import DEFAULT_TEXTURE_BUDGET_BYTES, plan_textures
from .variant import EVERY_SHADOW, Variant, light_features, shadow_features

RECEIVER_BOXES = 64  # cascades clip the view to each seen box up to this many, to their bounds past it
CASCADE_SAMPLE_FRAMES = 16  # the plan chooses a light's cascades and their size from at most this many frames
UNROLLED_LIGHTS = 4  # at most this many lights of each light-block group get compile-time indices
# The light block's size, from its declaration (renderer/blocks.py: pure numpy, no GL): a 16-byte
# header, then MAX_LIGHTS records and one zero record after them; tests/test_layers.py checks it.
LIGHT_BLOCK_BYTES = LIGHT_BLOCK.dtype(MAX_LIGHTS=MAX_LIGHTS).itemsize


@dataclass
class PlanSettings:
    """The parts of the render settings that change what is planned."""

    width: int = 1280
    height: int = 720
    specular_model: str | None = None
    shadow_resolution: int | None = None  # overrides every light's luces:shadow:resolution
    shadow_filter: str | None = None  # overrides every light's luces:shadow:filter
    shadow_budget_bytes: int = DEFAULT_BUDGET_BYTES
    shadow_reuse: bool = True
    aovs: tuple[str, ...] = ()
    sh_per_vertex: bool | None = None  # None: as the DomeLights say (luces:sh:perVertex)
    script_shadows: bool = False  # compile every shadow filter in, so scripts may add any shadow
    texture_budget_bytes: int = DEFAULT_TEXTURE_BUDGET_BYTES  # GPU memory for material textures
    instancing: bool = True  # draw the scene's instance groups instanced (RenderSettings.instancing)
    supersample: int = 1  # k x k shaded samples per pixel (RenderSettings.supersample)
    msaa: int = 1  # coverage samples per supersampled pixel (RenderSettings.msaa; renderer/plan/antialiasing.py)
    msaa_filter: str = "box"


@dataclass
class ShadowedLight:
    index: int  # into Scene.lights
    path: str
    cube: bool
    resolution: int
    first_tile: int
    filter: str
    aov_channel: int
    cascades: int = 1  # a distant light's maps along the view depth (renderer/shadows/frusta.py)
    view_fitted: bool = False  # the plan chose them: fitted to the view's slices, one map too

    @property
    def tiles(self) -> int:
        return 6 if self.cube else self.cascades


@dataclass
class FrameWork:
    """What one frame does: lights on, shadow maps rendered and reused, and their views."""

    time: float
    lights_on: list[int]
    shadow_renders: list[int]  # Scene.lights indices whose maps are drawn this frame
    shadow_reuses: list[int]  # ... whose maps from an earlier frame are still right
    views: dict[int, list[ShadowView]] = field(default_factory=dict)
    keys: dict[int, str] = field(default_factory=dict)  # what each map depends on (views, casters)


@dataclass
class Plan:
    variant: Variant
    shadowed: list[ShadowedLight]
    frames: list[FrameWork]
    atlas_size: tuple[int, int]  # width, height of the shadow atlas (renderer/shadows/atlas.py)
    memory: dict[str, int]
    left_out: list[str]
    warnings: list[str]
    antialiasing: dict[str, Any] = field(default_factory=dict)  # samples and target memory (antialiasing.py)

    @property
    def defines(self) -> dict[str, Any]:
        """The variant's ``#define``s (what tests and ``luces inspect`` read)."""
        return self.variant.defines()

    def shadowed_by_index(self) -> dict[int, ShadowedLight]:
        return {s.index: s for s in self.shadowed}


def _mesh_bounds(scene: Scene) -> list[tuple[np.ndarray, np.ndarray]]:
    return [m.bounds for m in scene.meshes]


class Planner:
    """Shadow views, keys and per-frame work; the renderer asks it for lights scripts changed."""

    def __init__(self, scene: Scene, frames: list[float], settings: PlanSettings, camera: Camera) -> None:
        self.scene, self.frames, self.settings, self.camera = scene, frames, settings, camera
        self.states = [frame_state(scene, t) for t in frames]  # the scene evaluated once per planned frame
        self.bounds = _mesh_bounds(scene)
        self.warnings: list[str] = []
        self.left_out: list[str] = []

    def shadowed_lights(self) -> list[ShadowedLight]:
        out: list[ShadowedLight] = []
        tile = 0
        aov = "shadow" in self.settings.aovs
        for i, light in enumerate(self.scene.lights):
            if light.kind == DOME:
                continue
            states = [frame.lights[i] for frame in self.states]
            if not any(s.shines for s in states):
                self.left_out.append(f"{light.path}: light is off on every frame (no light data, no shadow pass)")
                continue
            if not any(s.shadow.enabled for s in states):
                self.left_out.append(f"{light.path}: shadow:enable is false on every frame (no shadow map)")
                continue
            try:
                validate_settings(light.shadow, light.path)
            except SceneError as err:
                err.file = err.file or self.scene.source
                raise
            res = int(self.settings.shadow_resolution or light.shadow.resolution)
            cube = uses_cube(states[0])
            tiles = 6 if cube else 1
            if tile + tiles > MAX_SHADOW_TILES:
                self.warnings.append(f"{light.path}: renders without shadows: the shadow atlas holds at most "
                                     f"{MAX_SHADOW_TILES} tiles (6 per point light) and earlier lights use {tile}")
                continue
            cascades, fitted = 1, False
            if light.kind == DISTANT:
                cascades, res, fitted = self.cascade_layout(i, res)
            if tile + cascades > MAX_SHADOW_TILES:
                cascades = MAX_SHADOW_TILES - tile
                self.warnings.append(f"{light.path}: {cascades} shadow cascades: the shadow atlas holds at most "
                                     f"{MAX_SHADOW_TILES} tiles and earlier lights use {tile}")
            out.append(ShadowedLight(i, light.path, cube, res, tile, drawn_filter(light, self.settings),
                                     len(out) if aov else -1, cascades, fitted))
            tile += 6 if cube else cascades
        return out

    def cascade_layout(self, index: int, resolution: int) -> tuple[int, int, bool]:
        """Scene light ``index``'s (cascades, tile size, fitted to the view): ``luces:shadow:cascades``
        at ``resolution``, or where that is 0 the plan's choice over the sampled frames: the fewest
        cascades and the smallest size whose texels are no larger than pixels on all of them
        (renderer/shadows/frusta.py, choose_layout)."""
        authored = int(self.scene.lights[index].shadow.cascades)
        if authored or not self.states:
            return max(authored, 1), resolution, False
        step = max(1, len(self.states) // CASCADE_SAMPLE_FRAMES)
        fits = []
        for state in self.states[::step]:
            light = state.lights[index]
            receivers, casters = self.receivers_casters(light, state, self.instance_boxes(state))
            fits.append(CascadeFit(light, self.frustum(state), receivers, casters))
        count, size = choose_layout(fits, resolution, self.scene.lights[index].shadow.cascade_split_lambda,
                                    MAX_SHADOW_RESOLUTION)
        return count, size, True

    def texel_footprints(self, shadowed: list[ShadowedLight]) -> dict[int, float]:
        """Each shadowed light's texels per pixel on the first frame: the largest ratio of a texel's
        world size to a pixel's, over the receiver points the camera sees in its tiles (vertices of
        the view clipped to the seen boxes, and their centres); 0 where its tiles see none of them.
        Halving a map doubles it, so the map with the smallest ratio loses least."""
        if not self.states or not shadowed:
            return {}
        state = self.states[0]
        boxes = self.instance_boxes(state)
        frustum = self.frustum(state)
        seen = [b for b in boxes if b is not None and box_in_frustum(b, frustum.view_projection)]
        points = clip_slice_boxes(frustum, frustum.near, frustum.far, seen)
        points = np.vstack([points] + [np.clip((b[0] + b[1]) / 2, b[0], b[1])[None] for b in seen])
        if len(points) == 0:
            return {s.index: 0.0 for s in shadowed}
        homogeneous = np.hstack([points, np.ones((len(points), 1))])
        pixel = np.array([frustum.pixel(max(float(d), frustum.near))
                          for d in homogeneous @ frustum.depth_plane])
        out = {}
        for s in shadowed:
            light = state.lights[s.index]
            views, _ = self.views_for(light, s.cube, s.resolution, state, boxes, s.cascades, s.view_fitted)
            ratio = 0.0
            for v in views:
                clip = homogeneous @ v.view_projection.T
                inside = (clip[:, 3] > 0) & np.all(np.abs(clip[:, :3]) <= clip[:, 3:4], axis=1)
                if not inside.any():
                    continue
                texel = np.full(int(inside.sum()), v.texel_world) if v.orthographic else \
                    v.texel_world * np.linalg.norm(points[inside] - light.transform[:3, 3], axis=1)
                ratio = max(ratio, float(np.max(texel / pixel[inside])))
            out[s.index] = ratio
        return out

    def fit_budget(self, shadowed: list[ShadowedLight]) -> tuple[int, int]:
        """Atlas width and height. Over budget, maps are halved (each with a warning) where that costs the
        image least: the map whose texels are smallest on screen (texel_footprints) first, so the
        budget goes where the camera looks; among equals, the largest."""
        footprint = self.texel_footprints(shadowed)
        while True:
            sizes = [s.resolution for s in shadowed for _ in range(s.tiles)]
            width, height, _ = pack_tiles(sizes)
            if width * height * BYTES_PER_TEXEL <= self.settings.shadow_budget_bytes or not sizes:
                return width, height
            candidates = [s for s in shadowed if s.resolution > 64]
            if not candidates:
                from ..errors import RenderError
                raise RenderError("shadow maps do not fit the shadow memory budget even at 64x64",
                                  hint="raise --shadow-budget or disable some lights' shadows")
            chosen = min(candidates, key=lambda s: (round(footprint.get(s.index, 0.0), 3), -s.resolution * s.tiles))
            ratio = footprint.get(chosen.index, 0.0)
            seen = f"{ratio:.2f} texels per pixel where seen" if ratio > 0 else "its tiles see nothing the camera sees"
            self.warnings.append(f"{chosen.path}: shadow map lowered from {chosen.resolution} to "
                                 f"{chosen.resolution // 2} to fit the {self.settings.shadow_budget_bytes >> 20} MiB "
                                 f"shadow budget ({seen})")
            chosen.resolution //= 2
            footprint[chosen.index] = ratio * 2.0

    # -- per frame -----------------------------------------------------------------------------
    def instance_boxes(self, state: FrameState) -> list[tuple[np.ndarray, np.ndarray] | None]:
        boxes = []
        for inst, data in zip(state.instances, self.scene.instances):
            if not inst.visible:
                boxes.append(None)
                continue
            boxes.append(world_box(self.bounds[data.mesh], inst.transform))
        return boxes

    def light_work(self, light: LightState, cube: bool, resolution: int, state: FrameState,
                   boxes: list, cascades: int = 1, view_fitted: bool = False) -> tuple[list[ShadowView], str]:
        """The light's shadow views this frame and the key of its map: a digest of everything the
        map depends on (views, the casters they see and where, resolution, depth bias), so a map
        is reused exactly when it would be drawn the same."""
        views, casters = self.views_for(light, cube, resolution, state, boxes, cascades, view_fitted)
        digest = hashlib.sha1(f"{resolution}:{light.shadow.bias!r}".encode())
        for v in views:
            digest.update(v.view_projection.tobytes())
        for i in casters:
            digest.update(str(i).encode() + state.instances[i].transform.tobytes())
        return views, digest.hexdigest()

    def frustum(self, state: FrameState) -> ViewFrustum:
        """The main camera's frustum this frame (what cascades are fitted to)."""
        cam = state.camera(self.camera.path)
        return camera_frustum(view_matrix(cam), projection_matrix(cam, self.settings.width / self.settings.height),
                              self.settings.height)

    def caster_indices(self, light: LightState, state: FrameState, boxes: list) -> list[int]:
        return [i for i, (b, inst) in enumerate(zip(boxes, self.scene.instances))
                if b is not None and inst.cast_shadows and in_collection(light.shadow.shadow_link, inst.path)
                and np.linalg.det(state.instances[i].transform[:3, :3]) != 0.0]

    def receivers_casters(self, light: LightState, state: FrameState,
                          boxes: list) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[tuple[np.ndarray, np.ndarray]]]:
        """A distant light's receivers (the boxes the camera sees; past RECEIVER_BOXES of them,
        their bounds) and caster boxes."""
        f = self.frustum(state)
        seen = [b for b in boxes if b is not None and box_in_frustum(b, f.view_projection)]
        if not seen:
            seen = [b for b in boxes if b is not None] or [(np.zeros(3), np.zeros(3))]
        if len(seen) > RECEIVER_BOXES:
            seen = [union_box(seen)]
        return seen, [boxes[i] for i in self.caster_indices(light, state, boxes)]

    def views_for(self, light: LightState, cube: bool, resolution: int, state: FrameState,
                  boxes: list, cascades: int = 1, view_fitted: bool = False) -> tuple[list[ShadowView], list[int]]:
        """The light's shadow views this frame (``cascades`` of them for a distant light, fitted to
        the view's slices where there are several or ``view_fitted``) and the casters they can see."""
        casters = self.caster_indices(light, state, boxes)
        if light.kind == DISTANT:
            receivers, caster_boxes = self.receivers_casters(light, state, boxes)
            if cascades > 1 or view_fitted:
                views = cascade_views(light, self.frustum(state), receivers, caster_boxes, resolution, cascades,
                                      light.shadow.cascade_split_lambda)
            else:
                views = [distant_view(light, union_box(receivers), caster_boxes, resolution)]
        else:
            present = [b for b in boxes if b is not None]
            if cube:
                margin = cube_margin(resolution, light, present, drawn_filter(light, self.settings) == "pcss")
                views = cube_views(light, present, resolution, margin)
            else:
                views = [spot_view(light, present, resolution)]
        seen_casters = [i for i in casters if any(box_in_frustum(boxes[i], v.view_projection) for v in views)]
        return views, seen_casters

    def frame_work(self, shadowed: list[ShadowedLight]) -> list[FrameWork]:
        out: list[FrameWork] = []
        last: dict[int, tuple] = {}
        for state in self.states:
            boxes = self.instance_boxes(state)
            on = [i for i, light in enumerate(state.lights) if light.shines]
            work = FrameWork(state.time, on, [], [])
            for s in shadowed:
                light = state.lights[s.index]
                if s.index not in on or not light.shadow.enabled:
                    last.pop(s.index, None)
                    continue
                views, key = self.light_work(light, s.cube, s.resolution, state, boxes, s.cascades, s.view_fitted)
                work.views[s.index] = views
                work.keys[s.index] = key
                if self.settings.shadow_reuse and last.get(s.index) == key:
                    work.shadow_reuses.append(s.index)
                else:
                    work.shadow_renders.append(s.index)
                    last[s.index] = key
            out.append(work)
        return out


def slot_filters(filters: list[str], unrolled: int) -> tuple[int, ...]:
    """The filter codes compiled into the shadowed slots with constant indices (the first
    ``unrolled`` - 1; shaders/surface.frag): the cheapest of the planned lights' filters, so that
    the slot after them, which the do-while loop shades with every filter compiled in, holds the
    dearest, and a light with a cheap filter never runs a dear one's code (masked, on a CPU)."""
    codes = sorted(FILTERS[f] for f in filters)  # the codes ascend with the cost: hard, pcf, pcss
    return tuple(codes[:max(unrolled - 1, 0)])


def make_plan(scene: Scene, frames: list[float], settings: PlanSettings, camera: Camera) -> Plan:
    """Decide everything the render of ``frames`` needs (pure numpy; no GL context)."""
    planner = Planner(scene, frames, settings, camera)
    shadowed = planner.shadowed_lights()
    atlas = planner.fit_budget(shadowed)
    fields: dict[str, Any] = {}
    # The first few lights of each group get indices the compiler knows (see shaders/surface.frag).
    # Lights scripts add later are shaded by the loop after them: no recompile.
    direct = sum(1 for light in scene.lights if light.kind != DOME)
    fields["unrolled_shadowed"] = min(len(shadowed), UNROLLED_LIGHTS)
    fields["unrolled_lights"] = min(max(direct - len(shadowed), 0), UNROLLED_LIGHTS)
    fields["specular_phong"] = (settings.specular_model or scene.specular_model) == PHONG
    fields.update(light_features(scene.lights))
    # shadowed_slots: the fewest shadowed slots the light block holds (inert ones where a light is
    # off); the main pass reads the number in use from the block's header, so a shadow a script
    # adds takes one more slot without a recompile.
    fields["shadowed_slots"] = len(shadowed)
    if shadowed or settings.script_shadows:
        shadows = [scene.lights[s.index].shadow for s in shadowed]
        filters = [s.filter for s in shadowed]
        whole = [s.cube or (scene.lights[s.index].kind == DISTANT and s.cascades == 1) for s in shadowed]
        if settings.script_shadows:
            shadows, filters = shadows + [EVERY_SHADOW] * 3, filters + ["hard", "pcf", "pcss"]
            whole += [False] * 3
        fields.update(shadow_features(shadows, filters, whole, settings.supersample))
        # a light with a user shadow filter takes the do-while's slots: its copy's code is the registry's
        built_in = [s.filter for s in shadowed if SHADOW_FILTER not in scene.lights[s.index].shaders]
        fields["shadow_slot_filters"] = slot_filters(built_in, fields["unrolled_shadowed"])
        fields["shadowed_slots"] = max(len(shadowed), 1)  # the do-while shades one slot at least
        fields["shadow_cascades"] = any(s.cascades > 1 for s in shadowed)
        fields["shadow_contact"] = any(scene.lights[s.index].shadow.contact > 0 for s in shadowed)
        if "shadow" in settings.aovs and shadowed:
            fields["shadow_aov_targets"] = max(1, math.ceil(len(shadowed) / 4))
    else:
        planner.left_out.append("shadow code, shadow atlas and depth passes: no light casts shadows")
    domes = [light for light in scene.lights if needs_sh(light)]
    if domes:
        fields["sh_order"] = max(d.dome.order for d in domes)
        per_vertex = settings.sh_per_vertex if settings.sh_per_vertex is not None else \
            any(d.dome.per_vertex for d in domes)
        fields["sh_per_vertex"] = bool(per_vertex)
        if any(d.dome.shadowed for d in domes):
            fields["sh_shadowed"] = True  # transfer vectors are order 2 (renderer/lighting/sh_transfer.py)
            fields["sh_order"] = max(int(fields["sh_order"]), 2)
    else:
        planner.left_out.append("SH code and SH block: no DomeLight with a texture or SH coefficients")
    # MSAA's resolve matches each coverage sample against the shaded pixels' N and Z
    fields["geometry_aov"] = bool({"Z", "N"} & set(settings.aovs)) or settings.msaa > 1
    fields["vertex_color"] = any(m.colors is not None for m in scene.meshes)
    if not fields["vertex_color"]:
        planner.left_out.append("vertex colour attribute: no mesh has a per-vertex displayColor")
    textures = plan_textures(scene, settings.texture_budget_bytes)
    fields["textures"] = bool(textures.images)
    if not textures.images:
        planner.left_out.append("texture code, texture coordinates and tangents: no material reads a texture")
    planner.warnings.extend(textures.warnings)
    fields["instanced"] = settings.instancing and bool(scene.instance_groups)
    if not fields["instanced"]:
        planner.left_out.append("instanced programs and instance buffers: no PointInstancer group"
                                if settings.instancing else "instanced drawing: turned off")
    variant = Variant(**fields)
    geometry = sum(m.points.shape[0] * (24 + (24 if variant.textures else 0)) + m.triangles.shape[0] * 12
                   for m in scene.meshes)
    framebuffer = target_bytes(settings.width, settings.height, variant.color_targets, settings.supersample,
                               settings.msaa)
    memory = {"geometry": geometry, "shadow_atlas": atlas[0] * atlas[1] * BYTES_PER_TEXEL,
              "framebuffer": framebuffer, "light_block": LIGHT_BLOCK_BYTES,
              "sh_block": 16 * (variant.sh_order + 1) ** 2 if variant.sh_order is not None else 0,
              "textures": textures.bytes}
    work = planner.frame_work(shadowed)
    antialiasing = antialiasing_report(settings.supersample, settings.msaa, settings.msaa_filter, framebuffer)
    return Plan(variant, shadowed, work, atlas, memory, planner.left_out, planner.warnings, antialiasing)
