"""The scene's geometry on the GPU: each mesh uploaded once, with the vertex arrays the main and
depth programs draw it through, the per-instance transfer buffers of shadowed SH, the
per-vertex displayColor where the main program takes one (white for meshes without), and texture
coordinates with tangents where it samples textures (zeros for meshes without).

Uploaded before the first frame and never touched again: a frame only picks which vertex array
draws an instance. A vertex array belongs to one program in moderngl, so each surface program
(one per surface model, renderer/gl/main_pass.py) gets its own over the same buffers, made on its
first draw.

Instance groups (a PointInstancer's instances of one prototype, renderer/scene/model.py) each have
an instance buffer too: the model matrices of the members a frame draws together, one per
instance (divisor 1) for the INSTANCED programs, rewritten only on a frame where they changed. A
member with a zero, non-finite or mirroring scale draws on its own, as the passes draw any
instance: the face culling's winding is one per draw call.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np

from ..scene import Scene
from ..scene.frame import FrameState
from .counters import Counters


@dataclass
class GpuMesh:
    buffers: list[moderngl.Buffer]  # interleaved positions and normals, then triangle indices (then colours)
    depth_vao: moderngl.VertexArray | None = None
    color_format: tuple = ()  # the vertex colours as a vertex array's buffer format, where there are any
    uv_format: tuple = ()  # texture coordinates and tangents, likewise


@dataclass
class InstanceBatch:
    """One instance group's instanced draw on a frame: ``members`` (scene instance indices, in the
    instance buffer's order) are the visible ones with a positive, finite determinant."""

    group: int  # index into SceneGeometry.groups
    buffer: moderngl.Buffer  # (members, 16) float32 model matrices, column-major
    members: tuple[int, ...] = ()
    transforms: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))  # float64, as the members have them
    uploaded: bytes = b""  # what the buffer holds


class SceneGeometry:
    """Every mesh of ``scene`` in GL buffers; ``transfers`` (renderer/lighting/sh_transfer.py) adds the
    per-vertex transfer vectors of the instances that have them."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, depth_program: moderngl.Program | None,
                 transfers: Any = None, vertex_colors: bool = False, texture_coordinates: bool = False,
                 instanced: bool = False) -> None:
        """``instanced``: give the scene's instance groups instance buffers (the plan's variant
        says); members with transfer vectors of their own stay out of them."""
        self.ctx, self.scene = ctx, scene
        self.bytes_uploaded = 0
        self.meshes = [self._upload(mesh, depth_program, vertex_colors, texture_coordinates) for mesh in scene.meshes]
        self.transfers: dict[int, moderngl.Buffer] = {}
        for index, transfer in (transfers.per_instance.items() if transfers is not None else ()):
            vbo = ctx.buffer(np.ascontiguousarray(transfer, dtype=np.float32).tobytes())
            self.bytes_uploaded += vbo.size
            self.transfers[index] = vbo
        self._vaos: dict[tuple, moderngl.VertexArray] = {}
        self.groups = [tuple(i for i in group.members if i not in self.transfers)
                       for group in (scene.instance_groups if instanced else ())]
        self._batches = [InstanceBatch(g, ctx.buffer(reserve=64 * max(len(members), 1)))
                         for g, members in enumerate(self.groups)]
        self._synced: FrameState | None = None
        self.together: frozenset[int] = frozenset()  # the instances this frame's batches draw

    def _upload(self, mesh: Any, depth_program: moderngl.Program | None, vertex_colors: bool,
                texture_coordinates: bool) -> GpuMesh:
        interleaved = np.hstack([mesh.points, mesh.normals]).astype(np.float32)
        vbo = self.ctx.buffer(interleaved.tobytes())
        ibo = self.ctx.buffer(mesh.triangles.astype(np.uint32).tobytes())
        buffers = [vbo, ibo]
        color_format: tuple = ()
        if vertex_colors:  # the VERTEX_COLOR variant
            colors = mesh.colors if mesh.colors is not None else np.ones((len(mesh.points), 3))
            buffers.append(self.ctx.buffer(np.ascontiguousarray(colors, dtype=np.float32).tobytes()))
            color_format = (buffers[2], "3f", "in_color")
        uv_format: tuple = ()
        if texture_coordinates:  # the TEXTURES variant: (u, v, tangent xyz, handedness) per vertex
            n = len(mesh.points)
            uvs = mesh.uvs if mesh.uvs is not None else np.zeros((n, 2))
            tangents = mesh.tangents if mesh.tangents is not None else np.zeros((n, 4))
            buffers.append(self.ctx.buffer(np.hstack([uvs, tangents]).astype(np.float32).tobytes()))
            uv_format = (buffers[-1], "2f 4f", "in_uv", "in_tangent")
        self.bytes_uploaded += sum(buf.size for buf in buffers)
        depth_vao = None
        if depth_program is not None:
            depth_vao = self.ctx.vertex_array(depth_program, [(vbo, "3f 12x", "in_position")],
                                              index_buffer=ibo, index_element_size=4)
        return GpuMesh(buffers, depth_vao, color_format, uv_format)

    def batches(self, state: FrameState, counters: Counters) -> list[InstanceBatch]:
        """This frame's instanced draws, one per group with members to draw; an instance buffer is
        written only where its matrices changed since it was last written (counted in ``counters``).
        Both passes ask; the first ask of a frame does the work."""
        if self._synced is state:
            return [b for b in self._batches if b.members]
        together: set[int] = set()
        for batch, members in zip(self._batches, self.groups):
            shown = [i for i in members if state.instances[i].visible]
            transforms = np.array([state.instances[i].transform for i in shown]).reshape(-1, 4, 4)
            with np.errstate(invalid="ignore", over="ignore"):
                det = np.linalg.det(transforms[:, :3, :3]) if len(shown) else np.zeros(0)
            keep = np.isfinite(det) & (det > 0.0)
            batch.members = tuple(i for i, k in zip(shown, keep) if k)
            batch.transforms = transforms[keep]
            together.update(batch.members)
            data = np.ascontiguousarray(batch.transforms.transpose(0, 2, 1), dtype=np.float32).tobytes()
            if data != batch.uploaded:
                batch.buffer.write(data)
                batch.uploaded = data
                counters.bytes_uploaded += len(data)
        self._synced, self.together = state, frozenset(together)
        return [b for b in self._batches if b.members]

    def _main_content(self, mesh_index: int, transfer: moderngl.Buffer | None) -> list[tuple]:
        """The buffers and formats of a main-pass vertex array of the mesh ``mesh_index``."""
        mesh = self.meshes[mesh_index]
        content = [(mesh.buffers[0], "3f 3f", "in_position", "in_normal")]
        if transfer is not None:
            content.append((transfer, "3f 3f 3f 3f 3f 3f", "in_transfer0", "in_transfer1", "in_transfer2",
                            "in_transfer_back0", "in_transfer_back1", "in_transfer_back2"))
        if mesh.color_format:
            content.append(mesh.color_format)
        if mesh.uv_format:
            content.append(mesh.uv_format)
        return content

    def _vertex_array(self, key: tuple, program: moderngl.Program, mesh_index: int,
                      content: list[tuple]) -> moderngl.VertexArray:
        """A new vertex array of ``content``, kept under ``key``."""
        # skip_errors: a surface model that never reads the normal lets the GL drop in_normal
        vao = self._vaos[key] = self.ctx.vertex_array(program, content, index_buffer=self.meshes[mesh_index].buffers[1],
                                                      index_element_size=4, skip_errors=True)
        return vao

    def main_vao(self, index: int, program: moderngl.Program) -> tuple[moderngl.VertexArray, bool]:
        """The vertex array ``program`` draws instance ``index`` with, and whether it carries
        transfer vectors (an instance with them has its own; the others share their mesh's)."""
        transfer = self.transfers.get(index)
        mesh_index = self.scene.instances[index].mesh
        key = (-1 - index if transfer is not None else mesh_index, program.glo)
        vao = self._vaos.get(key)
        if vao is None:
            vao = self._vertex_array(key, program, mesh_index, self._main_content(mesh_index, transfer))
        return vao, transfer is not None

    def instanced_vao(self, batch: InstanceBatch, program: moderngl.Program, depth: bool = False) -> moderngl.VertexArray:
        """The vertex array the INSTANCED ``program`` draws ``batch`` with: its mesh's vertices
        (positions only for the ``depth`` program) and the group's instance buffer."""
        mesh_index = self.scene.instances[self.groups[batch.group][0]].mesh
        key = ("group", batch.group, program.glo)
        vao = self._vaos.get(key)
        if vao is None:
            content = [(self.meshes[mesh_index].buffers[0], "3f 12x", "in_position")] if depth else \
                self._main_content(mesh_index, None)
            vao = self._vertex_array(key, program, mesh_index, content + [(batch.buffer, "16f/i", "in_model")])
        return vao

    def depth_vao(self, index: int) -> moderngl.VertexArray:
        """The depth program's vertex array of instance ``index`` (a shadow caster)."""
        return self.meshes[self.scene.instances[index].mesh].depth_vao

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        for mesh in self.meshes:
            for buf in mesh.buffers:
                buf.release()
            if mesh.depth_vao is not None:
                mesh.depth_vao.release()
        for vbo in self.transfers.values():
            vbo.release()
        for batch in self._batches:
            batch.buffer.release()
