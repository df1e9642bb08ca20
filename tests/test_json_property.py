"""Property tests of the JSON scene loader: documents drawn from the published schema load or fail
with a Luces error, never a traceback; documents broken on purpose always give a located JsonError.

hypothesis-jsonschema draws from a copy of schemas/scene.schema.json with its $refs inlined (it
cannot resolve refs that carry sibling keywords) and its arrays capped at three items, a
restriction of the schema, so every drawn document is valid under the real one (checked).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis_jsonschema import from_schema

from renderer.errors import LucesError
from renderer.io.json_errors import JsonError
from renderer.io.json_scene import load_json, schemas

SCHEMA = schemas()["scene"]
EXAMPLES = settings(max_examples=25, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])


def _merge(a: Any, b: Any) -> Any:
    """allOf of two schemas whose only overlap is nested ``properties`` (a ``true`` meets a schema)."""
    if a is True:
        return b
    if b is True:
        return a
    out = dict(a)
    for key, value in b.items():
        both = isinstance(out.get(key), (dict, bool)) and isinstance(value, (dict, bool))
        out[key] = _merge(out[key], value) if both else value
    return out


def _inline(node: Any, defs: dict) -> Any:
    if isinstance(node, dict):
        if "$ref" in node:
            target = _inline(defs[node["$ref"].rsplit("/", 1)[1]], defs)
            rest = {k: _inline(v, defs) for k, v in node.items() if k != "$ref"}
            return _merge(target, rest)
        out = {k: _inline(v, defs) for k, v in node.items() if k != "$defs"}
        if out.get("type") == "array":
            out["maxItems"] = min(out.get("maxItems", 3), max(3, out.get("minItems", 0)))
        return out
    if isinstance(node, list):
        return [_inline(v, defs) for v in node]
    return node


DRAWABLE = _inline(SCHEMA, SCHEMA["$defs"])
DRAWABLE["$schema"] = "http://json-schema.org/draft-07/schema#"  # same keywords; far cheaper metaschema
DOCUMENTS = from_schema(DRAWABLE)
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def _save(folder: Path, doc: Any, name: str) -> Path:
    path = folder / name
    path.write_text(json.dumps(doc, indent=1))
    return path


@EXAMPLES
@given(doc=DOCUMENTS)
def test_documents_drawn_from_the_schema_load_or_fail_cleanly(doc: dict, tmp_path: Path) -> None:
    assert VALIDATOR.is_valid(doc)
    path = _save(tmp_path, doc, "drawn.json")
    try:
        scene, render = load_json(path)
    except LucesError as err:
        assert str(err)  # a message a person can read (names that point nowhere, missing files ...)
        return
    assert len(scene.instances) == len(doc["instances"])
    assert len(scene.lights) == len(doc.get("lights", []))
    assert render["resolution"] == tuple(doc.get("render", {}).get("resolution", (1280, 720)))


def _containers(node: Any, path: tuple = ()) -> list[tuple[tuple, Any]]:
    out = [(path, node)] if isinstance(node, (dict, list)) else []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        out.extend(_containers(value, path + (key,)))
    return out


def _mutate(doc: dict, how: str, pick: int) -> Any:
    """Break ``doc`` in a way no document valid under the schema can be broken."""
    if how == "top-level list":
        return [doc]
    containers = _containers(doc)
    if how == "unknown key":  # every object in the schema forbids unknown properties
        dicts = [node for _, node in containers if isinstance(node, dict)]
        dicts[pick % len(dicts)]["zz_not_a_property"] = 1
        return doc
    # a number or boolean where only numbers, booleans or objects may be: replaced by a string
    leaves = [(node, key) for _, node in containers
              for key, value in (node.items() if isinstance(node, dict) else enumerate(node))
              if isinstance(value, (int, float, bool))]
    node, key = leaves[pick % len(leaves)]
    node[key] = "not a number"
    return doc


@EXAMPLES
@given(doc=DOCUMENTS, how=st.sampled_from(["unknown key", "string for a number", "top-level list"]),
       pick=st.integers(min_value=0, max_value=10_000))
def test_broken_documents_give_located_errors(doc: dict, how: str, pick: int, tmp_path: Path) -> None:
    broken = _mutate(doc, how, pick)
    assert not VALIDATOR.is_valid(broken)
    path = _save(tmp_path, broken, "broken.json")
    try:
        load_json(path)
    except JsonError as err:
        lines = path.read_text().count("\n") + 1
        assert err.problems
        for problem in err.problems:
            assert 1 <= problem.line <= lines and problem.column >= 1, problem
            assert problem.reason
    else:
        raise AssertionError(f"{how} was accepted")
