"""Shadow data with no GL in it: the ``luces:shadow:*`` settings and the atlas layout.

The loaders, the plan and renderer/gl/shadows.py share these, so no loader imports GL.
"""
