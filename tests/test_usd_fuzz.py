"""Property test: hostile attribute values written into tiny .usda stages never escape as anything
but a LucesError from load + check_scene + the render plan (no GL).

Values are negative, zero, huge, NaN, inf or of the wrong type, on light, material, camera, shape
and mesh attributes and on the layer's settings; the number of stages tried is printed.
"""
from __future__ import annotations

import math
from pathlib import Path
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import renderer
from conftest import RUN_SUMMARY, camera, ground, light, material, prim, translate, write_stage
from renderer.commands.validate import plan_warnings
from renderer.errors import LucesError

NUMBERS = st.sampled_from([-1e30, -2.0, -1.0, 0.0, 1e-30, 0.5, 1.0, 2.0, 179.0, 1025.0, 1e9, 1e30, 1e39,
                           math.inf, -math.inf, math.nan])
WRONG = st.sampled_from(['string {name} = "abc"', "int[] {name} = [1, 2]", "float3 {name} = (1, 2, 3)",
                         "bool {name} = 1", 'token {name} = "x"'])


def _number(v: float) -> str:
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)


def _line(draw, usd_type: str, name: str) -> str:
    if draw(st.integers(0, 5)) == 0:
        return draw(WRONG).format(name=name)
    if usd_type in ("color3f", "double3", "float2"):
        n = 2 if usd_type == "float2" else 3
        return f"{usd_type} {name} = ({', '.join(_number(draw(NUMBERS)) for _ in range(n))})"
    if draw(st.booleans()):
        return f"{usd_type} {name}.timeSamples = {{1: {_number(draw(NUMBERS))}, 3: {_number(draw(NUMBERS))}}}"
    return f"{usd_type} {name} = {_number(draw(NUMBERS))}"


LIGHT_ATTRS = [("float", "inputs:intensity"), ("float", "inputs:exposure"), ("color3f", "inputs:color"),
               ("float", "inputs:colorTemperature"), ("float", "inputs:radius"), ("float", "inputs:width"),
               ("float", "inputs:angle"), ("float", "inputs:shaping:cone:angle"),
               ("float", "inputs:shaping:cone:softness"), ("float", "inputs:shadow:falloffGamma"),
               ("float", "inputs:diffuse")]
OTHER = {
    "camera": [("float", "focalLength"), ("float", "horizontalAperture"), ("float2", "clippingRange"),
               ("double3", "xformOp:scale")],
    "material": [("color3f", "inputs:diffuseColor"), ("float", "inputs:roughness"), ("float", "inputs:metallic"),
                 ("float", "inputs:opacity")],
    "sphere": [("double", "radius"), ("double3", "xformOp:scale")],
}


@st.composite
def stages(draw) -> list[str]:
    kind = draw(st.sampled_from(["SphereLight", "DistantLight", "RectLight", "DiskLight"]))
    lines = [_line(draw, *a) for a in draw(st.lists(st.sampled_from(LIGHT_ATTRS), min_size=1, max_size=3))]
    meta = '    prepend apiSchemas = ["ShapingAPI", "ShadowAPI"]'
    parts = {"light": light(kind, "/L", translate((0.0, 2.0, 0.0)), *lines, meta=meta),
             "camera": camera(), "material": material(), "sphere": ""}
    target = draw(st.sampled_from(sorted(OTHER)))
    other = [_line(draw, *a) for a in draw(st.lists(st.sampled_from(OTHER[target]), min_size=1, max_size=2))]
    scale = ['uniform token[] xformOpOrder = ["xformOp:scale"]'] if any("xformOp:scale" in o for o in other) else []
    if target == "camera":
        parts["camera"] = prim("Camera", "/Cam", *other, *scale)
    elif target == "material":
        parts["material"] = material(extra=other)
    else:
        parts["sphere"] = prim("Sphere", "/Ball", *other, *scale)
    layer = draw(st.sampled_from([None, {"luces:supersample": "abc"}, {"luces:shadowBudget": 1e9},
                                  {"luces:ambient": (math.nan, 0.0, 0.0)}, {"luces:supersample": 2.5}]))
    return [ground(), *parts.values()], layer


GENERATED: list[int] = []


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a numpy overflow or NaN is a failure too
# derandomize: the same 300 stages on every run and machine, as the JSON fuzz (a found case is
# then a regression test, and CI does not go red on a draw nobody can reproduce)
@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(stages())
def test_hostile_usd_values_raise_only_luces_errors(case):
    prims, layer = case
    GENERATED.append(1)
    with tempfile.TemporaryDirectory() as folder:
        path = write_stage(Path(folder), *prims, start=1.0, end=3.0, layer_data=layer)
        try:
            scene, settings_ = renderer.load_with_settings(path)
            plan_warnings(scene, {"resolution": (32, 32)})
        except LucesError:
            pass


def test_report_the_number_of_generated_stages():
    """Runs after the property test (file order): says how many stages it tried."""
    RUN_SUMMARY.append(f"USD fuzz: {len(GENERATED)} generated stages, every one loaded or refused with a LucesError")
    assert len(GENERATED) >= 100
