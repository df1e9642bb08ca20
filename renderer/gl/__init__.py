"""Everything that touches OpenGL (moderngl): context, shader registry, passes."""
