"""Fuzz test: JSON scenes drawn from schemas/scene.schema.json go through everything before the
GPU (load, renderer/scene/checks.py, the environment's SH, the render plan) and, every
RENDER_EVERY-th one, a 16x16 frame on the session GL context. Anything raised but a LucesError
fails with the document shown.

Whole documents drawn from the schema are almost all refused for names that point nowhere (and
cost a second each to draw), so each part is drawn from its own sub-schema of
tests/test_json_property.py's drawable copy (refs inlined, arrays capped at three items) and the
parts are joined with names that refer to each other; every document is still checked valid
under the real schema. The count of documents is printed and recorded (``record_property``) by
the last test of the file, which also asserts the minimum.
"""
from __future__ import annotations

import json
import tempfile
import traceback
from pathlib import Path
from typing import Any

import moderngl
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis_jsonschema import from_schema

import renderer
from renderer.commands.validate import plan_warnings
from renderer.errors import LucesError
from renderer.frame_loop import Renderer, RenderSettings
from conftest import RUN_SUMMARY
from test_json_property import DRAWABLE, VALIDATOR

PLANNED_EXAMPLES = 2000  # through load, checks and plan
RENDER_EVERY = 20  # of those, this fraction also renders a frame
SIZE = 16
COUNTS = {"documents": 0, "loaded": 0, "planned": 0, "rendered": 0, "refused": 0}


POOL_SIZE = 80  # parts of each kind drawn from the schema, combined into PLANNED_EXAMPLES documents


def _part(schema: dict) -> st.SearchStrategy:
    return from_schema({**schema, "$schema": DRAWABLE["$schema"]})


_TOP = DRAWABLE["properties"]
_GROUPS = ("materials", "meshes", "instances", "lights", "cameras")
_SETTINGS = {name: _part(_TOP[name]) for name in ("fps", "up_axis", "meters_per_unit", "specular_model",
                                                   "ambient", "render")}


def _drawn(strategy: st.SearchStrategy, count: int) -> list[Any]:
    """``count`` values of ``strategy``, drawn by a @given run of its own."""
    out: list[Any] = []

    @settings(max_examples=count, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def keep(value: Any) -> None:
        out.append(value)

    keep()
    return out


# POOL_SIZE schema-drawn parts per group, drawn once at import (a @given may not run inside
# another): hypothesis-jsonschema takes 10 to 100 ms for one light or camera, so drawing them afresh
# for every document would allow a few hundred documents in the time budget, not thousands.
POOL = {group: _drawn(_part(_TOP[group]["items"]), POOL_SIZE) for group in _GROUPS}


def _fix(part: Any) -> Any:
    """What the loader refuses on purpose and the schema cannot say, made right so that most
    documents get past loading: a matrix's last row is [0, 0, 0, 1]."""
    if isinstance(part, dict):
        out = {k: _fix(v) for k, v in part.items()}
        if isinstance(out.get("matrix"), list) and len(out["matrix"]) == 4:
            out["matrix"] = out["matrix"][:3] + [[0, 0, 0, 1]]
        return out
    return [_fix(v) for v in part] if isinstance(part, list) else part


def _named(draw: Any, group: str, prefix: str, low: int, high: int) -> list[dict]:
    items = draw(st.lists(st.sampled_from(POOL[group]), min_size=low, max_size=high))
    return [{**_fix(item), "name": f"{prefix}{i}"} for i, item in enumerate(items)]


@st.composite
def documents(draw: Any) -> dict:
    """A scene of schema-drawn parts whose references resolve, over a short frame range."""
    doc: dict[str, Any] = {"version": 1, "start": draw(st.sampled_from([0, 1, 2.5])),
                           "end": draw(st.sampled_from([1, 3, 4]))}
    for name, strategy in _SETTINGS.items():
        if draw(st.booleans()):
            doc[name] = draw(strategy)
    doc["materials"] = _named(draw, "materials", "m", 0, 2)
    doc["meshes"] = [m if "file" not in m else {"name": m["name"], "shape": "cube"}
                     for m in _named(draw, "meshes", "g", 1, 2)]
    doc["instances"] = _named(draw, "instances", "i", 1, 3)
    for inst in doc["instances"]:
        inst["mesh"] = draw(st.sampled_from([m["name"] for m in doc["meshes"]]))
        inst.pop("material", None)
        if doc["materials"] and draw(st.booleans()):
            inst["material"] = draw(st.sampled_from([m["name"] for m in doc["materials"]]))
    doc["lights"] = _named(draw, "lights", "l", 0, 3)
    for light in doc["lights"]:  # links would name instances that do not exist
        light.pop("shadow_link", None)
    doc["cameras"] = _named(draw, "cameras", "c", 1, 1)
    render = doc.get("render", {})
    for name in ("camera", "frames"):  # random names and frame specs are refused (tested elsewhere)
        render.pop(name, None)
    render["aovs"] = [a for a in render.get("aovs", []) if not a.startswith("shadow.")]
    return doc


def _frames(scene: Any) -> list[float]:
    """Start and end: where the checks sample too, without planning a million-frame range."""
    return sorted({float(scene.start), float(scene.end)})


def _run(doc: dict, ctx: moderngl.Context | None) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "drawn.json"
        path.write_text(json.dumps(doc))
        scene, file_settings = renderer.load_with_settings(path)
        COUNTS["loaded"] += 1
        plan_warnings(scene, {**file_settings, "frames": _frames(scene), "resolution": (SIZE, SIZE)})
        COUNTS["planned"] += 1
        if ctx is not None:
            opts = RenderSettings(width=SIZE, height=SIZE, shadow_resolution=16, camera=file_settings["camera"])
            image = Renderer(scene, opts, ctx=ctx, frames=[float(scene.start)]).frame(float(scene.start))
            assert image.shape == (SIZE, SIZE, 4)
            COUNTS["rendered"] += 1


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a numpy overflow or NaN is a failure too
@settings(max_examples=PLANNED_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
@given(doc=documents())
def test_drawn_documents_raise_only_luces_errors(doc: dict, gl_ctx: moderngl.Context) -> None:
    assert VALIDATOR.is_valid(doc)
    COUNTS["documents"] += 1
    try:
        _run(doc, gl_ctx if COUNTS["documents"] % RENDER_EVERY == 0 else None)
    except LucesError as err:
        COUNTS["refused"] += 1
        assert str(err)
    except Exception:
        raise AssertionError(f"{traceback.format_exc()}\ndocument:\n{json.dumps(doc, indent=1)}") from None


def test_report_the_number_of_documents(record_property) -> None:
    """Runs after the fuzz test (file order): how many documents each stage saw."""
    for name, value in COUNTS.items():
        record_property(name, value)
    RUN_SUMMARY.append(f"JSON fuzz: {COUNTS['documents']} documents, {COUNTS['loaded']} loaded, {COUNTS['planned']} planned, "
          f"{COUNTS['rendered']} rendered at {SIZE}x{SIZE}, {COUNTS['refused']} refused with a LucesError")
    assert COUNTS["documents"] >= PLANNED_EXAMPLES
    assert COUNTS["planned"] > 0 and COUNTS["rendered"] > 0
