"""The plan as stable, JSON-ready data: what ``luces inspect`` prints and pipelines read."""
from __future__ import annotations

from typing import Any

from ..scene import DISTANT, Scene
from .planner import Plan


def plan_report(plan: Plan, scene: Scene) -> dict[str, Any]:
    """The plan as stable, JSON-ready data (``luces inspect --json``)."""
    shadowed = plan.shadowed_by_index()
    lights = []
    for i, light in enumerate(scene.lights):
        s = shadowed.get(i)
        entry: dict[str, Any] = {"path": light.path, "kind": light.kind, "spot": light.is_spot,
                                 "animated": light.transform.is_animated or light.intensity.is_animated,
                                 "shadowed": s is not None}
        if light.ies is not None:
            entry["ies"] = {"file": light.ies.file, "angle_scale": light.ies.angle_scale,
                            "normalize": light.ies.normalize, "symmetry": light.ies.profile.symmetry,
                            "peak_candela": light.ies.profile.peak, "summary": light.ies.describe()}
        if s is not None:
            entry["shadow"] = {"map": "cube" if s.cube else ("orthographic" if light.kind == DISTANT
                                                              else "perspective"),
                               "resolution": s.resolution, "tiles": s.tiles, "filter": s.filter,
                               "bias": light.shadow.bias, "normal_offset": light.shadow.normal_offset,
                               "kernel": light.shadow.kernel, "cascades": s.cascades}
            if s.cascades > 1:
                entry["shadow"]["cascade_split_lambda"] = light.shadow.cascade_split_lambda
        lights.append(entry)
    frames = [{"time": w.time, "lights_on": [scene.lights[i].path for i in w.lights_on],
               "shadow_renders": [scene.lights[i].path for i in w.shadow_renders],
               "shadow_reuses": [scene.lights[i].path for i in w.shadow_reuses],
               # each cascaded light's split depths (m along the view) and its tiles' texels (m)
               "cascade_splits": {scene.lights[i].path: [v.split for v in views[:-1]]
                                  for i, views in w.views.items() if shadowed[i].cascades > 1},
               "cascade_texels": {scene.lights[i].path: [v.texel_world for v in views]
                                  for i, views in w.views.items() if shadowed[i].cascades > 1}}
              for w in plan.frames]
    total = {"shadow_renders": sum(len(w.shadow_renders) for w in plan.frames),
             "shadow_reuses": sum(len(w.shadow_reuses) for w in plan.frames),
             "shadow_tiles_drawn": sum(shadowed[i].tiles for w in plan.frames for i in w.shadow_renders)}
    defines = plan.variant.defines()
    return {"scene": scene.source, "variant": {k: defines[k] for k in sorted(defines)},
            "programs": ["surface"] + (["depth"] if plan.shadowed else []),
            "lights": lights, "frames": frames, "totals": total,
            "memory_bytes": dict(plan.memory), "atlas_size": list(plan.atlas_size),
            "antialiasing": dict(plan.antialiasing),
            "left_out": list(plan.left_out), "warnings": list(plan.warnings)}
