"""The ``luces:shadow:*`` settings of a light: their limits, the filter codes and the check that
a light's settings are renderable.

The limits are the input table's rows (renderer/scene/inputs.py), written there once; this module
names them for the shadow code and checks settings that did not come through a loader (a script's
or a job's change) the way the USD reader checks authored ones.
"""
from __future__ import annotations

from typing import Protocol

from ..scene import ShadowSettings, inputs
from ..scene.radiometry import shaded_as_area

SETTINGS: tuple[inputs.Input, ...] = tuple(r for r in inputs.INPUTS if r.in_shadow and not r.animated)
_BY_NAME = {r.scene_name: r for r in SETTINGS}

AUTO = "auto"  # the filter row's default: the plan chooses (drawn_filter); no shader sees it
# The shaders' FILTER_* codes (shaders/include/shadows.glsl) are the filter row's order.
FILTERS: dict[str, int] = {name: code for code, name in enumerate(c for c in _BY_NAME["filter"].choices if c != AUTO)}
MIN_SHADOW_RESOLUTION = int(_BY_NAME["resolution"].range.min)
MAX_SHADOW_RESOLUTION = int(_BY_NAME["resolution"].range.max)
MAX_KERNEL = int(_BY_NAME["kernel"].range.max)
MAX_SOFT_TEXELS = 64  # widest PCSS disk radius; a cube face's margin bounds it too (frusta.cube_margin)


class _Filtered(Protocol):
    kind: str
    treat_as_point: bool
    shadow: object  # ShadowSettings or ShadowState: both have .filter


class RenderFilter(Protocol):
    shadow_filter: str | None  # the render's filter for every shadow, if it sets one
    supersample: int


def drawn_filter(light: _Filtered, render: RenderFilter) -> str:
    """The filter ``light``'s shadow is drawn with in ``render`` (PlanSettings, or the registry's
    copy of them): its shadow_filter, else the light's luces:shadow:filter, where that is "auto"
    (the default) PCSS for a light shaded as an area in a supersampled frame, else PCF.

    An area light's shadow has a penumbra as wide as the light makes it, which PCF's texel-wide
    edge does not draw; PCSS does, for 48 taps a pixel. At 1x they cost the demo 1.6 to 1.7x its
    frame, where its error is mostly the sun's edges; supersampled, a pixel's samples share the
    taps (SHADOW_PCSS_SHARE, shaders/filters/pcss.glsl), the penumbrae are what is left to gain,
    and they cost 1.3 to 1.4x (docs/cascades.md, "Cost and what is left")."""
    chosen = render.shadow_filter or light.shadow.filter
    if chosen != AUTO:
        return chosen
    return "pcss" if render.supersample > 1 and shaded_as_area(light.kind, light.treat_as_point) else "pcf"


def validate_settings(settings: ShadowSettings, where: str, file: str | None = None) -> None:
    """Reject settings no shadow map can honour, naming the light (``where``)."""
    for row in SETTINGS:
        inputs.check_setting(row, getattr(settings, row.scene_name), file=file, where=where)
