"""Every kind of bad JSON input gives the stated message, JSON pointer, line and column, all at once,
and never a traceback (through the CLI too)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from renderer.cli import main
from renderer.io.json_errors import MAX_FILE_BYTES, MAX_INLINE_ITEMS, JsonError
from renderer.io.json_scene import load_job, load_json

BASE = {
    "version": 1,
    "meshes": [{"name": "box", "shape": "cube"}],
    "instances": [{"name": "box", "mesh": "box"}],
    "lights": [{"name": "key", "kind": "sphere"}],
    "cameras": [{"name": "cam", "transform": {"translate": [0, 0, 5]}}],
}


def write(folder: Path, text: str, name: str = "scene.json") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def problems(path: Path, loader=load_json) -> list:
    with pytest.raises(JsonError) as info:
        loader(path)
    return info.value.problems


def where(text: str, needle: str, nth: int = 0) -> tuple[int, int]:
    """1-based (line, column) of the nth occurrence of ``needle`` in ``text``."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    return text.count("\n", 0, at) + 1, at - (text.rfind("\n", 0, at) + 1) + 1


def test_not_json_at_all(tmp_path: Path) -> None:
    (p,) = problems(write(tmp_path, "scene:\n  lights: []\n"))
    assert (p.line, p.column) == (1, 1)
    assert p.reason == "not JSON: found 's' where a value should start"
    (usd,) = problems(write(tmp_path, '#usda 1.0\n(\n    upAxis = "Y"\n)\n', "layer.json"))
    assert "USD layer" in usd.hint


def test_empty_file(tmp_path: Path) -> None:
    (p,) = problems(write(tmp_path, "  \n"))
    assert p.reason == "the file is empty"


def test_trailing_comma_points_at_the_comma(tmp_path: Path) -> None:
    text = '{\n  "version": 1,\n  "meshes": [\n    {"name": "a", "shape": "cube"},\n  ]\n}\n'
    (p,) = problems(write(tmp_path, text))
    line, column = where(text, "},")
    assert (p.line, p.column) == (line, column + 1)
    assert p.reason == "trailing comma before ']'"
    assert "no comma after the last item" in p.hint


def test_other_syntax_errors_keep_jsons_position(tmp_path: Path) -> None:
    text = '{\n  "version": 1\n  "meshes": []\n}\n'
    (p,) = problems(write(tmp_path, text))
    assert (p.line, p.column) == (3, 3)
    assert p.reason == "not valid JSON: Expecting ',' delimiter"


def test_wrong_top_level_type(tmp_path: Path) -> None:
    (p,) = problems(write(tmp_path, json.dumps([BASE])))
    assert p.where == "(top level)"
    assert p.reason == "the top level must be an object ({...}), not an array of 1 items"


def test_newer_version_is_refused_clearly(tmp_path: Path) -> None:
    text = json.dumps({**BASE, "version": 2, "a_field_from_the_future": True}, indent=2)
    (p,) = problems(write(tmp_path, text))
    assert p.where == "version"
    assert (p.line, p.column) == where(text, "2,")
    assert p.reason == "scene format version 2 is newer than this Luces reads (version 1)"
    assert p.hint == "upgrade Luces, or write the scene for version 1"


def test_missing_mesh_file_is_resolved_against_the_json_folder(tmp_path: Path, monkeypatch) -> None:
    folder = tmp_path / "shots"
    folder.mkdir()
    doc = {**BASE, "meshes": [{"name": "box", "file": "geo/statue.usda"}]}
    text = json.dumps(doc, indent=2)
    monkeypatch.chdir(tmp_path)
    (p,) = problems(write(folder, text))
    assert p.where == "meshes/0/file"
    assert (p.line, p.column) == where(text, '"geo/statue.usda"')
    assert p.reason == f'mesh file "geo/statue.usda" not found (looked for {folder / "geo/statue.usda"})'


def test_missing_layer_of_a_job(tmp_path: Path) -> None:
    text = json.dumps({"version": 1, "scene": "stage/courtyard.usda"}, indent=2)
    (p,) = problems(write(tmp_path, text, "job.json"), load_job)
    assert p.where == "scene"
    assert (p.line, p.column) == where(text, '"stage/')
    assert p.reason.startswith('scene file "stage/courtyard.usda" not found (looked for ')


def test_huge_inline_array_is_refused_with_the_stated_limit(tmp_path: Path) -> None:
    n = MAX_INLINE_ITEMS + 1
    text = ('{"version": 1, "meshes": [{"name": "big", "triangles": [[0, 1, 2]],\n "points": ['
            + ",".join(["[0,0,0]"] * n) + ']}], "instances": [], "cameras": []}')
    (p,) = problems(write(tmp_path, text))
    assert p.where == "meshes/0/points"
    assert (p.line, p.column) == (2, 12)
    assert p.reason == f"{n} items is over the limit of {MAX_INLINE_ITEMS} items in one inline array"
    assert "USD file" in p.hint


def test_file_size_limit_bounds_memory(tmp_path: Path) -> None:
    path = tmp_path / "huge.json"
    with path.open("wb") as f:  # sparse: the limit is checked before anything is read
        f.truncate(MAX_FILE_BYTES + 1)
    (p,) = problems(path)
    assert p.reason == "the file is 64 MiB; JSON scenes are limited to 64 MiB"


def test_duplicate_light_names_point_at_the_second(tmp_path: Path) -> None:
    doc = {**BASE, "lights": [{"name": "key", "kind": "sphere"}, {"name": "fill", "kind": "rect"},
                              {"name": "key", "kind": "distant"}]}
    text = json.dumps(doc, indent=2)
    (p,) = problems(write(tmp_path, text))
    assert p.where == "lights/2/name"
    assert (p.line, p.column) == where(text, '"key"', 1)
    assert p.reason == 'duplicate light name "key" (lights/0 has it too)'


def test_value_above_maximum_reads_as_stated(tmp_path: Path) -> None:
    doc = {**BASE, "lights": [{"name": "a", "kind": "sphere"}, {"name": "b", "kind": "disk"},
                              {"name": "c", "kind": "sphere", "cone_angle": 120}]}
    text = json.dumps(doc, indent=2)
    path = write(tmp_path, text)
    (p,) = problems(path)
    line, column = where(text, "120")
    assert p.text(str(path)) == f"{path}:{line}:{column}: lights/2/cone_angle: 120 is above the maximum 90"


def test_unknown_keys_suggest_the_intended_one(tmp_path: Path) -> None:
    doc = {**BASE, "lights": [{"name": "key", "kind": "sphere", "intensty": 3, "shadow": {"resolutoin": 512}}]}
    text = json.dumps(doc, indent=2)
    first, second = problems(write(tmp_path, text))
    assert first.reason == "unknown property 'intensty' (did you mean 'intensity'?)"
    assert (first.line, first.column) == where(text, '"intensty"')
    assert second.where == "lights/0/shadow/resolutoin"
    assert second.reason == "unknown property 'resolutoin' (did you mean 'resolution'?)"


def test_property_of_another_light_kind(tmp_path: Path) -> None:
    doc = {**BASE, "lights": [{"name": "panel", "kind": "rect", "radius": 0.2}]}
    (p,) = problems(write(tmp_path, json.dumps(doc)))
    assert p.reason == "'radius' does not apply when kind is \"rect\" (only when it is \"sphere\" or \"disk\" or \"cylinder\")"


def test_every_problem_is_reported_at_once_in_file_order(tmp_path: Path) -> None:
    doc = {
        "version": 1,
        "meshes": [{"name": "ball", "shape": "sphre"}],
        "instances": [{"name": "ball", "mesh": "ball", "materail": "red"}],
        "lights": [{"name": "sun", "kind": "distant", "intensity": "bright"},
                   {"name": "s", "kind": "spot"}],
        "cameras": [{"name": "cam", "near": -1}],
        "render": {"resolution": [0, 10], "format": "exr"},
    }
    text = json.dumps(doc, indent=2)
    found = problems(write(tmp_path, text))
    assert [p.where for p in found] == ["meshes/0/shape", "instances/0/materail", "lights/0/intensity",
                                        "lights/1/kind", "cameras/0/near", "render/resolution/0", "render/format"]
    assert [(p.line, p.column) for p in found] == sorted((p.line, p.column) for p in found)
    reasons = {p.where: p.reason for p in found}
    assert reasons["meshes/0/shape"].endswith("(did you mean 'sphere'?)")
    assert reasons["lights/0/intensity"] == ('expected a number or keyframes ({"keyframes": [...]}), '
                                             'got a string ("bright")')
    assert reasons["lights/1/kind"] == '"spot" is not one of "distant", "sphere", "rect", "disk", "cylinder", "dome"'
    assert reasons["cameras/0/near"] == "-1 must be greater than 0"
    assert reasons["render/format"] == '"exr" is not one of "half", "float"'


def test_semantic_problems_are_located_too(tmp_path: Path) -> None:
    doc = {**BASE,
           "meshes": [{"name": "tri", "points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 3]]}],
           "instances": [{"name": "a", "mesh": "tir"}],
           "lights": [{"name": "key", "kind": "sphere", "intensity": {"keyframes": [
               {"time": 5, "value": 1}, {"time": 5, "value": 2}]}}]}
    text = json.dumps(doc, indent=2)
    found = {p.where: p for p in problems(write(tmp_path, text))}
    assert found["meshes/0/triangles/0"].reason == "vertex index 3 is out of range: the mesh has 3 points"
    assert found["instances/0/mesh"].reason == "no mesh named \"tir\" (did you mean 'tri'?)"
    assert found["lights/0/intensity/keyframes/1/time"].reason == \
        "keyframe time 5 is not after the previous one (5)"
    assert (found["instances/0/mesh"].line, found["instances/0/mesh"].column) == where(text, '"tir"')


def test_repeated_keys_and_non_finite_numbers(tmp_path: Path) -> None:
    text = '{\n  "version": 1,\n  "version": 1\n}'
    (p,) = problems(write(tmp_path, text))
    assert (p.where, p.line, p.column) == ("version", 3, 3)
    assert p.reason == "property 'version' appears twice in the same object"
    text = json.dumps(BASE).replace('"kind": "sphere"', '"kind": "sphere", "intensity": NaN, "exposure": 1e999')
    found = problems(write(tmp_path, text))
    assert [p.reason for p in found] == ["NaN is not a finite 64-bit number", "Infinity is not a finite 64-bit number"]
    assert [p.column for p in found] == [text.index("NaN") + 1, text.index("1e999") + 1]


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.json"
    path.write_bytes('{"version": 1,\n "meshes": [{"name": "\u00e9t\u00e9 caf'.encode() + b'\xe9"}]}')
    (p,) = problems(path)
    column = len(' "meshes": [{"name": "\u00e9t\u00e9 caf') + 1  # counted in characters, not bytes
    assert (p.line, p.column, p.reason) == (2, column, "not UTF-8 text (byte 0xe9)")


def test_job_light_changes_are_checked_against_the_scene(tmp_path: Path) -> None:
    write(tmp_path, json.dumps(BASE))
    text = json.dumps({"version": 1, "scene": "scene.json",
                       "lights": {"kee": {"intensity": 2}, "key": {"angle": 3}}}, indent=2)
    first, second = problems(write(tmp_path, text, "job.json"), load_job)
    assert first.reason == "no light \"kee\" (did you mean 'key'?)"
    assert (first.line, first.column) == where(text, '"kee"')
    assert second.where == "lights/key/angle"
    assert second.reason == "angle does not apply to sphere lights"


def test_cli_prints_one_line_per_problem_and_no_traceback(tmp_path: Path, capsys) -> None:
    doc = {**BASE, "lights": [{"name": "key", "kind": "sphere", "cone_angle": 120, "colour": [1, 1, 1]}]}
    text = json.dumps(doc, indent=2)
    path = write(tmp_path, text)
    assert main(["validate", str(path)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{path}: not usable"
    (l1, c1), (l2, c2) = where(text, "120"), where(text, '"colour"')
    assert out[1:] == [f"  {path}:{l1}:{c1}: lights/0/cone_angle: 120 is above the maximum 90",
                       f"  {path}:{l2}:{c2}: lights/0/colour: unknown property 'colour' (did you mean 'color'?)"]
    assert main(["render", str(path), "-o", str(tmp_path / "x.####.exr")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "lights/0/cone_angle: 120 is above the maximum 90" in err


def test_start_after_the_default_end(tmp_path: Path) -> None:
    text = json.dumps({**BASE, "start": 10}, indent=2)
    (p,) = problems(write(tmp_path, text))
    assert (p.where, p.reason, p.hint) == ("start", "end 1 is before start 10", "end defaults to 1")
    assert (p.line, p.column) == where(text, "10")


def test_a_vertex_index_past_int64_is_a_located_problem(tmp_path: Path) -> None:
    """Found by the property test: the first bad triangle fits an int64, a later one does not."""
    doc = {**BASE, "meshes": [{"name": "tri", "points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                               "triangles": [[0, 1, 7], [0, 1, 2 ** 96]]}],
           "instances": [{"name": "a", "mesh": "tri"}]}
    found = {p.where: p for p in problems(write(tmp_path, json.dumps(doc, indent=2)))}
    assert found["meshes/0/triangles/0"].reason == "vertex index 7 is out of range: the mesh has 3 points"


def test_a_point_past_float32_is_a_located_problem(tmp_path: Path) -> None:
    """Found by the property test (an overflow warning): points are stored as 32-bit floats, so a
    coordinate the GL would hold as inf is refused where it is written, not rendered as NaN."""
    doc = {**BASE, "meshes": [{"name": "tri", "points": [[0, 0, 0], [1e39, 0, 0], [0, 1, 0]],
                               "triangles": [[0, 1, 2]]}],
           "instances": [{"name": "a", "mesh": "tri"}]}
    found = {p.where: p for p in problems(write(tmp_path, json.dumps(doc, indent=2)))}
    assert found["meshes/0/points/1"].reason == "a coordinate is too large: points are 32-bit floats, at most 3.4e38"


def test_a_shape_too_large_for_float32_is_a_located_problem(tmp_path: Path) -> None:
    """Found by the property test: a plane 1e200 m wide overflowed computing its winding; any shape
    whose points pass float32 is refused where it is written."""
    doc = {**BASE, "meshes": [{"name": "big", "shape": "plane", "width": 1e200, "length": 1e200}],
           "instances": [{"name": "a", "mesh": "big"}]}
    found = {p.where: p for p in problems(write(tmp_path, json.dumps(doc, indent=2)))}
    assert found["meshes/0"].reason == "the plane is too large: points are 32-bit floats, at most 3.4e38"
