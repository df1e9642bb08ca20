"""The render plan, decided before any GL: the planner (planner.py), the typed shader variant
(variant.py) and the plan as data for ``luces inspect`` (report.py). Pure numpy; imports no GL."""
from .planner import LIGHT_BLOCK_BYTES, UNROLLED_LIGHTS, FrameWork, Plan, Planner, PlanSettings, ShadowedLight, make_plan
from .report import plan_report
from .variant import Variant, light_features, missing_features, shadow_features

__all__ = ["LIGHT_BLOCK_BYTES", "UNROLLED_LIGHTS", "FrameWork", "Plan", "Planner", "PlanSettings", "ShadowedLight",
           "Variant", "light_features", "make_plan", "missing_features", "plan_report", "shadow_features"]
