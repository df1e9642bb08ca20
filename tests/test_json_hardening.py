"""Hostile JSON input (issue 14): the schemas state renderer/limits.py's limits, and deep nesting,
unreadable files, BOMs, job cycles, reversed frame ranges, bad SH cache files and SH radiance past
float32 are each a located LucesError, never a traceback. Real files through the real loaders."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import renderer
from renderer import limits
from renderer.lighting import sh
from renderer.commands.validate import load_any
from renderer.errors import SceneError
from renderer.io.json_errors import JsonError
from renderer.io.json_scene import is_job, load_json, schemas
from test_json_errors import BASE


# Where each schema states a limit of renderer/limits.py: (schema, pointer, expected value).
STATED = [
    ("scene", "/properties/lights/maxItems", limits.MAX_LIGHTS),
    ("scene", "/$defs/render/properties/resolution/items/maximum", limits.MAX_RESOLUTION),
    ("scene", "/$defs/render/properties/shadow_resolution/maximum", limits.MAX_SHADOW_RESOLUTION),
    ("scene", "/$defs/shadow/properties/resolution/maximum", limits.MAX_SHADOW_RESOLUTION),
    ("job", "/properties/lights/additionalProperties/properties/shadow/properties/resolution/maximum",
     limits.MAX_SHADOW_RESOLUTION),
    ("scene", "/$defs/dome/properties/order/maximum", limits.MAX_SH_ORDER),
    ("scene", "/$defs/dome/properties/coefficients/maxItems", (limits.MAX_SH_ORDER + 1) ** 2),
    ("scene", "/$defs/mesh/anyOf/0/properties/points/maxItems", limits.MAX_INLINE_ITEMS),
    ("scene", "/$defs/mesh/anyOf/0/properties/triangles/maxItems", limits.MAX_INLINE_ITEMS),
    ("scene", "/$defs/mesh/anyOf/0/properties/normals/maxItems", limits.MAX_INLINE_ITEMS),
]


def _at(doc: dict, ptr: str) -> object:
    for part in ptr.strip("/").split("/"):
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return doc


def write(folder: Path, doc: object, name: str = "scene.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("kind,ptr,value", STATED, ids=[p for _, p, _ in STATED])
def test_schemas_state_the_limits_of_limits_py(kind: str, ptr: str, value: int) -> None:
    assert _at(schemas()[kind], ptr) == value


def test_frame_limit_is_stated_where_frames_are_given() -> None:
    scene = schemas()["scene"]
    for ptr in ("/properties/end/description", "/$defs/render/properties/frames/description"):
        assert f"at most {limits.MAX_FRAMES} frames" in _at(scene, ptr)


def test_too_many_lights_point_at_lights(tmp_path: Path) -> None:
    lights = [{"name": f"l{i}", "kind": "sphere"} for i in range(limits.MAX_LIGHTS + 1)]
    with pytest.raises(JsonError) as info:
        load_json(write(tmp_path, {**BASE, "lights": lights}))
    assert info.value.problems[0].pointer == "/lights"
    assert f"at most {limits.MAX_LIGHTS}" in info.value.problems[0].reason


@pytest.mark.parametrize("depth", [limits.MAX_JSON_DEPTH + 1, 10_000])
def test_deep_nesting_is_located_before_validation(tmp_path: Path, depth: int) -> None:
    text = json.dumps({**BASE, "render": {"aovs": ["Z"]}}).replace('["Z"]', "[" * depth + "]" * depth)
    path = tmp_path / "deep.json"
    path.write_text(text)
    with pytest.raises(JsonError) as info:
        renderer.load(path)
    problem = info.value.problems[0]
    assert "nested more than 64 levels" in problem.reason
    assert problem.pointer.startswith("/render/aovs/0/0")
    assert problem.pointer.count("/") == limits.MAX_JSON_DEPTH  # the first container past the limit
    assert problem.line == 1 and text[problem.column - 1] == "["


def test_nesting_within_the_limit_reaches_the_schema(tmp_path: Path) -> None:
    depth = limits.MAX_JSON_DEPTH - 3  # 3 levels above: the top object, render, aovs
    text = json.dumps({**BASE, "render": {"aovs": ["Z"]}}).replace('["Z"]', "[" * depth + "]" * depth)
    path = tmp_path / "deep.json"
    path.write_text(text)
    with pytest.raises(JsonError) as info:
        load_json(path)
    assert "expected a string" in info.value.problems[0].reason


@pytest.mark.parametrize("make", ["directory", "fifo", "not utf-8"])
def test_unreadable_files_are_one_line_errors_naming_the_file(tmp_path: Path, make: str) -> None:
    path = tmp_path / "scene.json"
    if make == "directory":
        path.mkdir()
    elif make == "fifo":
        os.mkfifo(path)  # opening it would block: it must not be read at all
    else:
        path.write_bytes(b'{"version": 1, "meshes": "\xff"}')
    with pytest.raises(SceneError) as info:
        renderer.load(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert not is_job(path)


def test_permission_denied_is_a_one_line_error(tmp_path: Path) -> None:
    path = write(tmp_path, BASE)
    path.chmod(0)
    try:
        readable = os.access(path, os.R_OK)  # root reads anything: then the file simply loads
        if readable:
            assert renderer.load(path).lights
        else:
            with pytest.raises(SceneError, match="cannot read the scene file"):
                renderer.load(path)
    finally:
        path.chmod(0o644)


def test_bom_prefixed_job_is_a_job_for_load_and_validate(tmp_path: Path) -> None:
    write(tmp_path, BASE)
    job = tmp_path / "job.json"
    job.write_bytes(b"\xef\xbb\xbf" + json.dumps({"version": 1, "scene": "scene.json",
                                                  "render": {"resolution": [32, 16]}}).encode())
    assert is_job(job)
    scene, settings = renderer.load_with_settings(job)
    assert settings["resolution"] == (32, 16) and len(scene.lights) == 1
    assert load_any(job)[0] == "job"


def test_job_cycles_name_the_chain_of_files(tmp_path: Path) -> None:
    write(tmp_path, {"version": 1, "scene": "b.json"}, "a.json")
    write(tmp_path, {"version": 1, "scene": "a.json"}, "b.json")
    with pytest.raises(JsonError) as info:
        renderer.load(tmp_path / "a.json")
    problem = info.value.problems[0]
    assert problem.pointer == "/scene" and info.value.file == str(tmp_path / "b.json")
    assert f"cycle: {tmp_path / 'a.json'} -> {tmp_path / 'b.json'} -> {tmp_path / 'a.json'}" in problem.reason


def test_a_job_of_a_job_applies_both_in_order(tmp_path: Path) -> None:
    write(tmp_path, BASE)
    write(tmp_path, {"version": 1, "scene": "scene.json", "render": {"resolution": [32, 32]},
                     "lights": {"key": {"intensity": 2}}}, "inner.json")
    write(tmp_path, {"version": 1, "scene": "inner.json", "render": {"resolution": [16, 16]}}, "outer.json")
    scene, settings = renderer.load_with_settings(tmp_path / "outer.json")
    assert settings["resolution"] == (16, 16)
    assert float(scene.lights[0].intensity.at(1.0)) == pytest.approx(2.0)


def test_end_before_start_is_located_at_end(tmp_path: Path) -> None:
    with pytest.raises(JsonError) as info:
        load_json(write(tmp_path, {**BASE, "start": 5, "end": 2}))
    assert info.value.problems[0].pointer == "/end"
    assert "before start" in info.value.problems[0].reason


@pytest.mark.parametrize("content", [b"", b"not numpy", b"\x93NUMPY\x01\x00"])
def test_bad_sh_cache_file_is_a_cache_miss_and_replaced(tmp_path: Path, content: bytes) -> None:
    image = np.ones((8, 16, 3))
    path = tmp_path / f"{sh.projection_key(image, 2)}.npy"
    path.write_bytes(content)
    coeffs = sh.project_cached(image, 2, tmp_path)
    assert coeffs[0] == pytest.approx([np.sqrt(4 * np.pi)] * 3, rel=1e-9)
    assert np.load(path) == pytest.approx(coeffs, rel=1e-12)  # replaced by the good projection
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left behind


def test_sh_coefficients_past_float32_are_located(tmp_path: Path) -> None:
    dome = {"name": "sky", "kind": "dome", "dome": {"coefficients": [[4e38, 0, 0]] + [[0, 0, 0]] * 8}}
    with pytest.raises(JsonError) as info:
        load_json(write(tmp_path, {**BASE, "lights": [dome]}))
    assert info.value.problems[0].pointer == "/lights/0/dome/coefficients"


def test_sh_radiance_scaled_past_float32_is_refused_before_the_first_frame(tmp_path: Path) -> None:
    dome = {"name": "sky", "kind": "dome", "intensity": 1e3,
            "dome": {"coefficients": [[1e36, 1e36, 1e36]] + [[0, 0, 0]] * 8}}
    with pytest.raises(SceneError) as info:
        renderer.load(write(tmp_path, {**BASE, "lights": [dome]}))
    assert info.value.where == "/World/Lights/sky" and "32-bit float" in info.value.message


def test_peak_bound_holds_over_the_sphere() -> None:
    coeffs = sh.PRESETS["grace_cathedral"]
    directions = sh._fibonacci_sphere(2000)
    bound = sh.peak_bound(coeffs)
    assert np.all(np.abs(sh.evaluate(coeffs, directions)) <= bound[None, :])
    assert np.all(np.abs(sh.irradiance(coeffs, directions, clamp=False)) <= bound[None, :])
