"""The ``luces:shadow:*`` settings of a light: their limits, the filter codes and the check that
a light's settings are renderable.

The limits are the input table's rows (renderer/scene/inputs.py), written there once; this module
names them for the shadow code and checks settings that did not come through a loader (a script's
or a job's change) the way the USD reader checks authored ones.
"""
from __future__ import annotations

from ..scene import ShadowSettings, inputs

SETTINGS: tuple[inputs.Input, ...] = tuple(r for r in inputs.INPUTS if r.in_shadow and not r.animated)
_BY_NAME = {r.scene_name: r for r in SETTINGS}

# The shaders' FILTER_* codes (shaders/include/shadows.glsl) are the filter row's order.
FILTERS: dict[str, int] = {name: code for code, name in enumerate(_BY_NAME["filter"].choices)}
MIN_SHADOW_RESOLUTION = int(_BY_NAME["resolution"].range.min)
MAX_SHADOW_RESOLUTION = int(_BY_NAME["resolution"].range.max)
MAX_KERNEL = int(_BY_NAME["kernel"].range.max)
MAX_SOFT_TEXELS = 64  # widest PCSS disk radius; a cube face's margin bounds it too (frusta.cube_margin)


def validate_settings(settings: ShadowSettings, where: str, file: str | None = None) -> None:
    """Reject settings no shadow map can honour, naming the light (``where``)."""
    for row in SETTINGS:
        inputs.check_setting(row, getattr(settings, row.scene_name), file=file, where=where)
