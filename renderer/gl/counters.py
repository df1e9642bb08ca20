"""What the renderer actually did, counted by the passes as they work (tests check it against the plan)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Counters:
    """What the renderer actually did (checked against the plan)."""

    programs_compiled: int = 0
    frames: int = 0
    main_passes: int = 0
    shadow_passes: int = 0  # tiles drawn
    shadow_reuses: int = 0  # lights whose maps were reused on a frame
    bytes_uploaded: int = 0
    sh_projections: int = 0  # environment maps reduced to SH for this scene (renderer/lighting/environment.py)
    sh_cache_hits: int = 0  # ... of which came from the disk cache
    light_evaluations: int = 0  # lights evaluated (tracks, overrides, emission): one per light per frame
    draw_calls: int = 0  # every draw of the main and shadow passes, instanced or not
    instanced_draws: int = 0  # ... of which drew an instance group (renderer/gl/geometry.py) in one call
    instances_drawn: int = 0  # instances those instanced calls drew
