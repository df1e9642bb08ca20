"""Contact shadows: a depth pre-pass of the shadow casters from the main camera, which the main
pass marches through towards each light whose ``luces:shadow:contact`` is above 0
(shaders/include/shadows.glsl, ``contact_visibility``).

It closes the leaks no depth bias can: where a shadow map's texel straddles a caster's
silhouette (light creeping in along the inside edges of a closed box) the short screen-space
march towards the light still meets the caster. Drawn only when some light asks for it.
"""
from __future__ import annotations

from typing import Callable

import moderngl
import numpy as np


class ContactDepth:
    """The casters' depth from the main camera, in a texture the main pass samples."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        self.ctx = ctx
        self.texture = ctx.depth_texture(size)
        self.sampler = ctx.sampler(texture=self.texture, filter=(moderngl.NEAREST, moderngl.NEAREST),
                                   compare_func="", repeat_x=False, repeat_y=False)
        self.fbo = ctx.framebuffer(depth_attachment=self.texture)
        self.view_projection = np.eye(4)

    def draw(self, view_projection: np.ndarray, draw_casters: Callable[[np.ndarray], None]) -> None:
        """Depth-only pass of ``draw_casters(view_projection)`` (GL's default depth mapping)."""
        self.view_projection = view_projection
        self.fbo.use()
        self.fbo.viewport = (0, 0, *self.texture.size)
        self.fbo.clear(depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)  # both faces, as in the shadow pass
        draw_casters(view_projection)

    def bind(self, program: moderngl.Program, unit: int) -> None:
        """The texture on ``unit`` and the matrix that made it, where the program reads them."""
        self.sampler.use(unit)
        m = self.view_projection
        for name, value in (("u_contact_depth", unit),
                            ("u_contact_view_projection", tuple(m.T.astype(np.float32).reshape(-1))),
                            # view depth back from NDC z: z_view = (m23 - z m33) / (z m32 - m22)
                            ("u_contact_depth_params", (m[2, 2], m[2, 3], m[3, 2], m[3, 3]))):
            if name in program:
                program[name].value = value

    def release(self) -> None:
        for obj in (self.fbo, self.sampler, self.texture):
            obj.release()
