"""Hostile USD input: every value the JSON schema refuses, degenerate cameras and geometry, limits,
radiometry overflow, composition errors and wrong types are located errors or located warnings at
load — never a traceback, never a silent change, and ``luces validate`` says what render will do.

Stages are real .usda text (tests/conftest.py); renders are 32x32 on llvmpipe.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import renderer
from conftest import attr, camera, ground, light, material, mesh, prim, translate, write_stage
from renderer.cli import main
from renderer.errors import SceneError
from renderer.limits import MAX_LIGHTS
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene import Camera, IesSettings, Light, Material, ShadowSettings
from renderer.scene.checks import check_scene
from renderer.scene import Track
from renderer.scene.inputs import ASSET, BOOL, CAMERA, CLAMP, COLOR, INPUTS, INT, MATERIAL, TOKEN, Input

REPO = Path(__file__).resolve().parents[1]
SCHEMA = json.loads((REPO / "schemas" / "scene.schema.json").read_text())
POS = (0.5, 2.0, 0.3)
_TYPE_NAMES = {"distant": "DistantLight", "sphere": "SphereLight", "rect": "RectLight", "disk": "DiskLight",
               "cylinder": "CylinderLight", "dome": "DomeLight"}


def stage(folder: Path, *extra: str, lights: tuple[str, ...] | None = None, cam: str | None = None,
          mat: str | None = None, **kw) -> Path:
    default_light = light("SphereLight", "/L", translate(POS), intensity=10.0, normalize=True)
    return write_stage(folder, ground(), mat or material(), cam or camera(),
                       *(lights if lights is not None else (default_light,)), *extra, **kw)


# -- the input table -----------------------------------------------------------------------------

def _resolve(ref_or_schema: dict) -> dict:
    while "$ref" in ref_or_schema:
        ref_or_schema = SCHEMA["$defs"][ref_or_schema["$ref"].rsplit("/", 1)[-1]]
    if "anyOf" in ref_or_schema:  # anim_*: the plain value is the first alternative
        return _resolve(ref_or_schema["anyOf"][0])
    if ref_or_schema.get("type") == "array":  # colours: the range of each item
        return _resolve(ref_or_schema["items"])
    return ref_or_schema


def _owners(applies: str) -> dict[str, dict]:
    """The JSON schema properties of a light kind, of "shadow" (any shadowed kind's), "ies" (any
    shaped kind's), "material" or "camera"."""
    defs = SCHEMA["$defs"]
    if applies in ("material", "camera"):
        return defs[applies]["properties"]
    if applies in ("shadow", "ies"):
        return _resolve(defs[applies])["properties"]
    return next(v["properties"] for v in defs["light"]["anyOf"] if v["properties"]["kind"]["const"] == applies)


def _schema_properties(row: Input) -> list[dict]:
    """The JSON schema property of the row's field for every object kind the row applies to."""
    owners = [_owners(row.group or applies) for applies in sorted(row.applies)]
    assert owners
    return [_resolve(o[row.scene_name]) for o in owners]


@pytest.mark.parametrize("row", INPUTS, ids=lambda r: r.usd)
def test_table_bounds_agree_with_the_json_schema(row):
    for prop in _schema_properties(row):
        if row.type == BOOL:
            assert prop["type"] == "boolean"
            continue
        if row.type == TOKEN:
            assert tuple(prop["enum"]) == row.choices and not row.range.bounded
            continue
        if row.type == ASSET:
            assert prop["type"] == "string" and not row.range.bounded
            continue
        assert prop["type"] == ("integer" if row.type == INT else "number")
        low = prop.get("exclusiveMinimum", prop.get("minimum"))
        assert (row.range.min, row.range.max, row.range.open_min) == \
               (low, prop.get("maximum"), "exclusiveMinimum" in prop), row.usd


# Schema properties that are no input: names, structure, and what USD holds elsewhere than in an
# input (visibility is UsdGeom's inherited attribute, near/far are the two ends of clippingRange,
# user shaders and their uniforms are luces:shader:* attributes, docs/shaders.md).
NOT_INPUTS = {"name", "kind", "transform", "visible", "shadow", "ies", "shadow_link", "light_link", "dome", "near", "far",
              "shaders", "uniforms", "shaderData"}
OBJECTS = ["distant", "sphere", "rect", "disk", "dome", "shadow", "ies", "material", "camera"]


@pytest.mark.parametrize("applies", OBJECTS)
def test_every_schema_input_has_a_row_and_every_row_a_schema_property(applies):
    group = applies if applies in ("shadow", "ies") else ""
    rows = {r.scene_name for r in INPUTS if r.group == group and (group or applies in r.applies)}
    schema = set(_owners(applies)) - NOT_INPUTS
    assert schema == rows, f"schema only: {sorted(schema - rows)}, table only: {sorted(rows - schema)}"


@pytest.mark.parametrize("row", INPUTS, ids=lambda r: r.usd)
def test_table_defaults_are_the_scene_defaults(row):
    kind = sorted(row.applies)[0]
    owner = Material() if row.applies == MATERIAL else Camera("/c", None) if row.applies == CAMERA else \
        ShadowSettings() if row.in_shadow else IesSettings() if row.group == "ies" else Light("/l", kind, None)
    value = getattr(owner, row.scene_name)
    assert isinstance(value, Track) == row.animated
    if row.type in (TOKEN, ASSET):
        assert value == row.default
    else:
        assert np.allclose(value.at(0) if row.animated else value, row.default, rtol=0, atol=1e-12)


def _prims_with(row: Input, value) -> dict:
    """Stage parts with the row's input authored as {1: a valid value, 5: ``value``} (a row that is
    not animated: as ``value``)."""
    good = row.default if row.type != COLOR else tuple(row.default)
    line = attr(row.value_type, row.usd, {1.0: good, 5.0: value} if row.animated else value)
    if row.applies == MATERIAL:
        return {"mat": material(extra=[line])}
    if row.applies == CAMERA:
        return {"cam": prim("Camera", "/Cam", attr("float2", "clippingRange", (0.01, 1000.0)), line)}
    kind = sorted(row.applies)[0]
    apis = [api for prefix, api in (("inputs:shaping:", "ShapingAPI"), ("inputs:shadow:", "ShadowAPI"))
            if row.usd.startswith(prefix)]
    meta = f"    prepend apiSchemas = [{', '.join(repr(a).replace(chr(39), chr(34)) for a in apis)}]" if apis else ""
    return {"lights": (light(_TYPE_NAMES[kind], "/L", translate(POS), line, meta=meta, intensity=10.0),)}


def _outside(row: Input) -> list[tuple[str, float]]:
    cases = []
    if row.range.min is not None:
        cases.append(("below", row.range.min if row.range.open_min else row.range.min - 1.0))
    if row.range.max is not None:
        cases.append(("above", row.range.max + 1.0))
    return cases


OUT_OF_RANGE = [(row, side, value) for row in INPUTS if row.type != BOOL for side, value in _outside(row)]


@pytest.mark.parametrize("row, side, value", OUT_OF_RANGE,
                         ids=[f"{r.usd}-{s}" for r, s, _ in OUT_OF_RANGE])
def test_every_out_of_range_value_is_a_located_error_or_a_clamping_warning(tmp_path, row, side, value):
    authored = (value, 0.5, 0.5) if row.type == COLOR else int(value) if row.type == INT else value
    path = stage(tmp_path, start=1.0, end=5.0, **_prims_with(row, authored))
    expected = f"attribute {row.usd} is {value:g}" if row.type != COLOR else f"attribute {row.usd} is ({value:g}, 0.5"
    at = "at time 5" if row.animated else ""
    where = "/Mat/S" if row.applies == MATERIAL else "/Cam" if row.applies == CAMERA else "/L"
    if row.beyond == CLAMP and row.usd_min <= value <= row.usd_max:
        scene = renderer.load(path)
        hits = [w for w in scene.warnings if expected in w and "at time 5" in w and w.startswith(where)]
        assert len(hits) == 1, scene.warnings
        owner = scene.materials[1] if row.applies == MATERIAL else scene.lights[0]
        owner = owner.shadow if row.in_shadow else owner
        bound = row.range.min if side == "below" else row.range.max
        assert np.min(getattr(owner, row.scene_name).values) == pytest.approx(bound) if side == "below" else \
            np.max(getattr(owner, row.scene_name).values) == pytest.approx(bound)
    else:
        with pytest.raises(SceneError) as err:
            renderer.load(path)
        text = str(err.value)
        assert text.startswith(f"{path}:{where}: {expected}") and at in text and side in text or \
            "not above" in text, text


@pytest.mark.parametrize("line, message", [
    ('string inputs:intensity = "abc"', "attribute inputs:intensity is 'abc', not a number"),
    ('float3 inputs:exposure = (1, 2, 3)', "attribute inputs:exposure is Gf.Vec3f(1.0, 2.0, 3.0), not a number"),
    ('string inputs:color = "red"', "attribute inputs:color is 'red', not a colour of three numbers"),
])
def test_a_non_number_input_is_a_located_error(tmp_path, line, message):
    path = stage(tmp_path, lights=(light("SphereLight", "/L", translate(POS), line),))
    with pytest.raises(SceneError, match=f"^{path}:/L: " + message.replace("(", r"\(").replace(")", r"\)")):
        renderer.load(path)


@pytest.mark.parametrize("key, value, message", [
    ("luces:supersample", "abc", "customLayerData luces:supersample is 'abc', not an integer"),
    ("luces:shadowBudget", "lots", "customLayerData luces:shadowBudget is 'lots', not an integer"),
    ("luces:ambient", "dim", "customLayerData luces:ambient is 'dim', not three numbers"),
])
def test_layer_settings_of_the_wrong_type_are_located_errors(tmp_path, key, value, message):
    path = stage(tmp_path, layer_data={key: value})
    with pytest.raises(SceneError, match=f"{path}:customLayerData: {message}"):
        renderer.load(path)


# -- cameras ---------------------------------------------------------------------------------

def _cam(*lines: str) -> str:
    return prim("Camera", "/Cam", *lines)


SINGULAR = np.diag([1.0, 0.0, 1.0, 1.0])


@pytest.mark.parametrize("cam, message", [
    (_cam(attr("float", "focalLength", 0.0)), "attribute focalLength is 0, not above 0"),
    (_cam(attr("float", "focalLength", -35.0)), "attribute focalLength is -35, not above 0"),
    (_cam(attr("float", "horizontalAperture", 0.0)), "attribute horizontalAperture is 0, not above 0"),
    (_cam(attr("float", "verticalAperture", 0.0)), "attribute verticalAperture is 0, not above 0"),
    (_cam(attr("float2", "clippingRange", (0.0, 10.0))), "attribute clippingRange is Gf.Vec2f(0.0, 10.0)"),
    (_cam(attr("float2", "clippingRange", (-1.0, 10.0))), "attribute clippingRange is Gf.Vec2f(-1.0, 10.0)"),
    (_cam(attr("float2", "clippingRange", (10.0, 1.0))), "attribute clippingRange is Gf.Vec2f(10.0, 1.0)"),
    (_cam(attr("float2", "clippingRange", (5.0, 5.0))), "attribute clippingRange is Gf.Vec2f(5.0, 5.0)"),
    (_cam(attr("bool", "clippingRange", True)), "attribute clippingRange is True, not 0 < near < far"),
    (_cam("double3 xformOp:scale.timeSamples = {1: (1, 1, 1), 3: (1, 0, 1), 4: (1, 1, 1)}",
          'uniform token[] xformOpOrder = ["xformOp:scale"]'), "camera transform is singular"),
], ids=["focal-0", "focal-negative", "h-aperture-0", "v-aperture-0", "near-0", "near-negative", "reversed",
        "empty-range", "not-a-pair", "scaled-to-0-at-frame-3"])
def test_degenerate_cameras_are_located_errors_at_load(tmp_path, cam, message):
    path = stage(tmp_path, cam=cam, start=1.0, end=5.0)
    with pytest.raises(SceneError) as err:
        renderer.load(path)
    assert str(err.value).startswith(f"{path}:/Cam: {message}"), str(err.value)
    if "singular" in message:
        assert "at time 3" in str(err.value)


# -- geometry ---------------------------------------------------------------------------------

TRI = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)]
DEGENERATE = {
    "flattened": (prim("Cube", "/Flat", "double3 xformOp:scale = (1, 0, 1)",
                       'uniform token[] xformOpOrder = ["xformOp:scale"]'),
                  "/Flat: scaled to 0 on an axis at every time: nothing to draw, skipped"),
    "sphere-radius-0": (prim("Sphere", "/Dot", attr("double", "radius", 0.0)),
                        "/Dot: radius is 0, not above 0: nothing to draw, skipped"),
    "cylinder-height-negative": (prim("Cylinder", "/Neg", attr("double", "height", -1.0)),
                                 "/Neg: height is -1, not above 0: nothing to draw, skipped"),
    "short-faces": (mesh("/Short", TRI + [(2.0, 0.0, 0.0)], [3, 2, 1], [0, 1, 2, 0, 3, 3]),
                    "/Short: skipped 2 faces with fewer than 3 vertices"),
    "negative-count": (mesh("/NegCount", TRI, [3, -3], [0, 1, 2]),
                       "/NegCount: faceVertexCounts holds a negative count (-3); mesh skipped"),
    "index-outside": (mesh("/Far", TRI, [3], [0, 1, 7]),
                      "/Far: faceVertexIndices: index 7 is outside the 3 points; mesh skipped"),
    "few-normals": (mesh("/FewN", TRI, [3], [0, 1, 2], attr("normal3f[]", "normals", [(0.0, 1.0, 0.0)])
                         + ' (\n    interpolation = "vertex"\n)'),
                    "/FewN: normals has 1 values, but vertex interpolation needs 3 elements (one per point)"),
    "normal-index-outside": (mesh("/BadNIdx", TRI, [3], [0, 1, 2],
                                  attr("normal3f[]", "primvars:normals", [(0.0, 1.0, 0.0)])
                                  + ' (\n    interpolation = "vertex"\n)',
                                  attr("int[]", "primvars:normals:indices", [0, 0, 4])),
                             "/BadNIdx: primvars:normals indices: index 4 is outside the 1 values"),
    "element-size": (mesh("/Elem", TRI, [3], [0, 1, 2],
                          attr("normal3f[]", "primvars:normals", [(0.0, 1.0, 0.0)] * 5)
                          + ' (\n    interpolation = "vertex"\n    elementSize = 2\n)'),
                     "/Elem: primvars:normals has 5 values in elements of elementSize 2, but vertex interpolation "
                     "needs 3 elements (one per point); primvar ignored"),
    "missing-material": (mesh("/Unbound", TRI, [3], [0, 1, 2], material_path="/Nowhere"),
                         "/Unbound: material:binding targets /Nowhere, which is not a Material prim"),
}


@pytest.mark.parametrize("case", list(DEGENERATE))
def test_degenerate_geometry_is_warned_once_and_skipped(tmp_path, case):
    part, warning = DEGENERATE[case]
    scene = renderer.load(stage(tmp_path, part))
    hits = [w for w in scene.warnings if w.startswith(warning)]
    assert len(hits) == 1, scene.warnings
    assert not any("NaN" in w for w in scene.warnings)


def test_a_stage_with_every_degenerate_part_still_renders(tmp_path, gl_ctx):
    scene = renderer.load(stage(tmp_path, *(part for part, _ in DEGENERATE.values())))
    assert {p for p, _ in DEGENERATE.values()} and len(scene.warnings) >= len(DEGENERATE)
    image = Renderer(scene, RenderSettings(width=32, height=32), ctx=gl_ctx).frame(1.0)
    assert np.all(np.isfinite(image)) and float(image[..., :3].max()) > 0.0


# -- limits and radiometry -------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["DistantLight", "SphereLight"])
def test_a_light_scaled_to_zero_at_one_time_is_a_located_error(tmp_path, kind):
    """A light emits along its -Z: scaled to 0 at frame 3, it has no direction there (the shadow
    frusta and the light block would divide by its zero axis)."""
    flat = translate(POS)
    flat[:3, :3] = 0.0
    path = stage(tmp_path, lights=(light(kind, "/L", {1.0: translate(POS), 3.0: flat}, intensity=1.0),),
                 start=1, end=3)
    with pytest.raises(SceneError, match=r"/L: light transform has no emission direction at time 3"):
        renderer.load(path)


def test_more_lights_than_the_limit_is_an_error_at_load_for_usd(tmp_path):
    many = tuple(light("SphereLight", f"/L{i}", translate(POS), intensity=1.0) for i in range(MAX_LIGHTS + 1))
    path = stage(tmp_path, lights=many)
    with pytest.raises(SceneError, match=f"{MAX_LIGHTS + 1} lights, more than the limit of {MAX_LIGHTS}"):
        renderer.load(path)


def test_more_lights_than_the_limit_is_an_error_at_load_for_json(tmp_path):
    doc = json.loads((REPO / "scenes" / "lambert_plane.json").read_text())
    doc.pop("$schema")
    doc["lights"] = [dict(doc["lights"][0], name=f"sun{i}") for i in range(MAX_LIGHTS + 1)]
    path = tmp_path / "many.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=f"lights: has {MAX_LIGHTS + 1} items; at most {MAX_LIGHTS} are allowed"):
        renderer.load(path)  # the schema states the limit, so the JSON loader refuses it first


@pytest.mark.parametrize("inputs, what", [
    ({"exposure": 1025.0}, "emission"),
    ({"intensity": {1.0: 1.0, 5.0: 1e30}, "exposure": {1.0: 0.0, 5.0: 100.0}}, "emission"),
    ({"radius": 1e30, "normalize": True}, "emitter size squared"),
], ids=["exposure-1025", "intensity-times-exposure-at-5", "radius-1e30"])
def test_radiometry_overflow_names_the_light_and_time(tmp_path, inputs, what):
    path = stage(tmp_path, lights=(light("SphereLight", "/Hot", translate(POS), **inputs),), start=1.0, end=5.0)
    with pytest.raises(SceneError) as err:
        renderer.load(path)
    text = str(err.value)
    assert text.startswith(f"{path}:/Hot: {what} is") and "32-bit float" in text, text
    assert ("at time 5" in text) if "at-5" in str(inputs) or isinstance(inputs.get("intensity"), dict) else True


def test_check_scene_accepts_a_plain_scene(tmp_path):
    scene = renderer.load(stage(tmp_path))
    check_scene(scene)
    assert scene.lights and scene.cameras


# -- composition and unreadable files ------------------------------------------------------------

def _composed(folder: Path) -> Path:
    """A stage with a missing sublayer, reference and payload, and a reference cycle via other.usda."""
    (folder / "other.usda").write_text('#usda 1.0\n(\n    defaultPrim = "X"\n)\n'
                                       'def Xform "X" (\n    references = @scene.usda@</Cycle>\n)\n{\n}\n')
    path = stage(folder, 'def Xform "Ref" (\n    references = @missing_ref.usda@\n)\n{\n}\n',
                 'def Xform "Pay" (\n    payload = @missing_payload.usda@\n)\n{\n}\n',
                 'def Xform "Cycle" (\n    references = @other.usda@\n)\n{\n}\n')
    text = path.read_text().replace("#usda 1.0\n(\n", '#usda 1.0\n(\n    subLayers = [@missing_sub.usda@]\n', 1)
    path.write_text(text)
    return path


COMPOSITION = {"sublayer": ("/", "missing_sub.usda"), "reference": ("/Ref", "missing_ref.usda"),
               "payload": ("/Pay", "missing_payload.usda"), "cycle": ("/Cycle", "Cycle detected")}


def test_composition_errors_are_one_located_warning_each_and_nothing_on_stderr(tmp_path, capfd):
    path = _composed(tmp_path)
    scene = renderer.load(path)
    err = capfd.readouterr().err
    assert "Warning" not in err and "stage.cpp" not in err, err
    for where, text in COMPOSITION.values():
        hits = [w for w in scene.warnings if w.startswith(f"{path}:{where}: ") and text in w]
        assert len(hits) == 1, (where, scene.warnings)
    assert all("\n" not in w and "anon:" not in w for w in scene.warnings)


def test_strict_makes_a_composition_error_a_scene_error(tmp_path):
    path = _composed(tmp_path)
    with pytest.raises(SceneError, match="composition error") as err:
        renderer.load(path, strict=True)
    assert str(err.value).startswith(str(path))
    code = main(["validate", "--strict", str(path)])
    assert code == 1


@pytest.mark.parametrize("text", ["garbage\n", '#usda 1.0\ndef Mesh "X"\n{\n    point3f[] points = [(0, 0, 0)\n'],
                         ids=["garbage", "truncated"])
def test_unreadable_usd_is_one_line_without_usd_internals(tmp_path, text):
    path = tmp_path / "bad.usda"
    path.write_text(text)
    with pytest.raises(SceneError) as err:
        renderer.load(path)
    message = str(err.value)
    assert "\n" not in message and "pxrInternal" not in message and "Error in" not in message
    assert message.startswith(f"{path}: cannot read USD: ")


# -- validate says what render does ----------------------------------------------------------------

@pytest.mark.parametrize("make", [
    lambda d: stage(d, lights=tuple(light("SphereLight", f"/L{i}", translate(POS)) for i in range(MAX_LIGHTS + 1))),
    lambda d: stage(d, lights=(light("SphereLight", "/Hot", translate(POS), exposure=1025.0),)),
    lambda d: stage(d, cam=_cam(attr("float", "focalLength", 0.0))),
    lambda d: stage(d, layer_data={"luces:supersample": "abc"}),
], ids=["too-many-lights", "overflow", "focal-0", "layer-type"])
def test_validate_refuses_what_render_refuses(tmp_path, capsys, make):
    path = make(tmp_path)
    assert main(["validate", str(path)]) == 1
    out = capsys.readouterr().out
    assert f"{path}: not usable" in out and "Traceback" not in out
    assert main(["render", str(path), "-o", str(tmp_path / "f.####.exr"), "--width", "32", "--height", "32",
                 "--quiet"]) == 1


def test_validate_accepts_and_lists_clamping_warnings(tmp_path, capsys):
    path = stage(tmp_path, lights=(light("SphereLight", "/L", translate(POS), intensity=-2.0),))
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "ok (USD stage)" in out and "attribute inputs:intensity is -2, below 0" in out
    assert math.isfinite(renderer.load(path).lights[0].intensity.at(1.0))
