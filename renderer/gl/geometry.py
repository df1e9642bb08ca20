"""The scene's geometry on the GPU: each mesh uploaded once, with the vertex arrays the main and
depth programs draw it through, the per-instance transfer buffers of shadowed SH, the
per-vertex displayColor where the main program takes one (white for meshes without), and texture
coordinates with tangents where it samples textures (zeros for meshes without).

Uploaded before the first frame and never touched again: a frame only picks which vertex array
draws an instance. A vertex array belongs to one program in moderngl, so each surface program
(one per surface model, renderer/gl/main_pass.py) gets its own over the same buffers, made on its
first draw.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from ..scene import Scene


@dataclass
class GpuMesh:
    buffers: list[moderngl.Buffer]  # interleaved positions and normals, then triangle indices (then colours)
    depth_vao: moderngl.VertexArray | None = None
    color_format: tuple = ()  # the vertex colours as a vertex array's buffer format, where there are any
    uv_format: tuple = ()  # texture coordinates and tangents, likewise


class SceneGeometry:
    """Every mesh of ``scene`` in GL buffers; ``transfers`` (renderer/lighting/sh_transfer.py) adds the
    per-vertex transfer vectors of the instances that have them."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, depth_program: moderngl.Program | None,
                 transfers: Any = None, vertex_colors: bool = False, texture_coordinates: bool = False) -> None:
        self.ctx, self.scene = ctx, scene
        self.bytes_uploaded = 0
        self.meshes = [self._upload(mesh, depth_program, vertex_colors, texture_coordinates) for mesh in scene.meshes]
        self.transfers: dict[int, moderngl.Buffer] = {}
        for index, transfer in (transfers.per_instance.items() if transfers is not None else ()):
            vbo = ctx.buffer(np.ascontiguousarray(transfer, dtype=np.float32).tobytes())
            self.bytes_uploaded += vbo.size
            self.transfers[index] = vbo
        self._vaos: dict[tuple[int, int], moderngl.VertexArray] = {}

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

    def main_vao(self, index: int, program: moderngl.Program) -> tuple[moderngl.VertexArray, bool]:
        """The vertex array ``program`` draws instance ``index`` with, and whether it carries
        transfer vectors (an instance with them has its own; the others share their mesh's)."""
        transfer = self.transfers.get(index)
        mesh_index = self.scene.instances[index].mesh
        key = (-1 - index if transfer is not None else mesh_index, program.glo)
        vao = self._vaos.get(key)
        if vao is None:
            mesh = self.meshes[mesh_index]
            content = [(mesh.buffers[0], "3f 3f", "in_position", "in_normal")]
            if transfer is not None:
                content.append((transfer, "3f 3f 3f 3f 3f 3f", "in_transfer0", "in_transfer1", "in_transfer2",
                                "in_transfer_back0", "in_transfer_back1", "in_transfer_back2"))
            if mesh.color_format:
                content.append(mesh.color_format)
            if mesh.uv_format:
                content.append(mesh.uv_format)
            # skip_errors: a surface model that never reads the normal lets the GL drop in_normal
            vao = self._vaos[key] = self.ctx.vertex_array(program, content, index_buffer=mesh.buffers[1],
                                                          index_element_size=4, skip_errors=True)
        return vao, transfer is not None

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
