"""Writes the generated parts of docs/json-format.md from schemas/scene.schema.json and
scenes/courtyard_small.json, and docs/inputs.md from the input table (renderer/scene/inputs.py)
(run: python docs/make_json_format.py; --check fails if either is stale).

Everything between the ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->`` markers is
replaced: the property tables (types and defaults from the schema), the error report of a broken
scene (from the real loader) and the complete example. docs/inputs.md is generated whole.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from renderer.scene import inputs  # noqa: E402  (the repository's package, not an installed one)

DOC = ROOT / "docs" / "json-format.md"
INPUTS_DOC = ROOT / "docs" / "inputs.md"
SCHEMA = json.loads((ROOT / "schemas" / "scene.schema.json").read_text())
JOB = json.loads((ROOT / "schemas" / "job.schema.json").read_text())
DEFS = SCHEMA["$defs"]


def type_of(prop: dict) -> str:
    """A schema in a few words: 'number >= 0, animatable', 'one of "X", "Y", "Z"' ..."""
    if "$ref" in prop:
        name = prop["$ref"].rsplit("/", 1)[1]
        if name.startswith("anim_"):
            return type_of(DEFS[name[5:]]) + ", animatable"
        if name in ("name",):
            return "name"
        if name in ("transform", "shadow", "ies", "shadow_link", "light_link", "dome", "render"):
            return f"[{name}](#{name.replace('_', '-')})"
        return type_of(DEFS[name])
    if "enum" in prop:
        return "one of " + ", ".join(f'`{json.dumps(v)}`' for v in prop["enum"])
    if "const" in prop:
        return f'`{json.dumps(prop["const"])}`'
    kind = prop.get("type", "any")
    if kind == "array":
        items = prop.get("items", {})
        n = prop.get("minItems")
        if n and n == prop.get("maxItems"):
            return f"[{n} x {type_of(items)}]"
        limit = f", at most {prop['maxItems']:,}" if "maxItems" in prop else ""
        return f"array of {type_of(items)}{limit}"
    bounds = []
    for key, op in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="), ("exclusiveMaximum", "<")):
        if key in prop:
            bounds.append(f"{op} {prop[key]:g}")
    return " ".join([kind] + [", ".join(bounds)] if bounds else [kind])


def table(props: dict, required: list[str] = (), note: dict[str, str] | None = None) -> str:
    rows = ["| property | type | default | meaning |", "|---|---|---|---|"]
    for name, prop in props.items():
        if name == "$schema":
            continue
        default = "required" if name in required else \
            (f"`{json.dumps(prop['default'])}`" if "default" in prop else "—")
        meaning = prop.get("description", "")
        if note and name in note:
            meaning += f" ({note[name]})"
        rows.append(f"| `{name}` | {type_of(prop)} | {default} | {meaning} |")
    return "\n".join(rows)


def light_table() -> str:
    """One table for every kind, with the kinds each property applies to."""
    kinds: dict[str, list[str]] = {}
    props: dict[str, dict] = {}
    for branch in DEFS["light"]["anyOf"]:
        kind = branch["properties"]["kind"]["const"]
        for name, prop in branch["properties"].items():
            props.setdefault(name, prop)
            kinds.setdefault(name, []).append(kind)
    all_kinds = kinds["kind"]
    note = {n: "only " + ", ".join(k) for n, k in kinds.items() if len(k) < len(all_kinds)}
    props["kind"] = {"enum": all_kinds, "description": "the UsdLux light type"}
    return table(props, ["name", "kind"], note)


def shape_table() -> str:
    rows = ["| shape | parameters (defaults: UsdGeom's) |", "|---|---|"]
    for branch in DEFS["mesh"]["anyOf"]:
        if "shape" in branch["properties"]:
            params = ", ".join(f"`{k}` {json.dumps(v['default'])}" + (f" ({type_of(v)})" if "enum" in v else "")
                               for k, v in branch["properties"].items() if k not in ("name", "shape"))
            rows.append(f"| `{branch['properties']['shape']['const']}` | {params} |")
    return "\n".join(rows)


BAD_SCENE = """{
  "version": 1,
  "meshes": [{"name": "floor", "shape": "plane", "axis": "Y"}, {"name": "table", "shape": "cube"}],
  "instances": [{"name": "floor", "mesh": "floor"}, {"name": "table", "mesh": "table"}],
  "lights": [
    {"name": "key", "kind": "sphere", "cone_angle": 120, "colour": [1, 0.9, 0.8]},
    {"name": "panel", "kind": "rect", "radius": 0.2},
    {"name": "key", "kind": "spot"}
  ],
  "cameras": [{"name": "cam", "near": 0}]
}
"""


def error_example() -> str:
    """What ``luces validate`` says about BAD_SCENE, run for real."""
    import tempfile

    from renderer.io.json_errors import JsonError
    from renderer.io.json_scene import load_json

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.json"
        path.write_text(BAD_SCENE)
        try:
            load_json(path)
        except JsonError as err:
            report = str(err).replace(str(path), "scene.json")
        else:
            raise SystemExit("BAD_SCENE loaded without problems")
    return f"```json\n{BAD_SCENE.rstrip()}\n```\n\n```\n{report}\n```"


def sections() -> dict[str, str]:
    mesh = {b["title"]: b for b in DEFS["mesh"]["anyOf"]}
    transform = {k: v for branch in DEFS["transform"]["anyOf"] for k, v in branch["properties"].items()}
    example = (ROOT / "scenes" / "courtyard_small.json").read_text().rstrip()
    return {
        "top": table(SCHEMA["properties"], SCHEMA["required"]),
        "keyframes": table(DEFS["keyframes"]["properties"], DEFS["keyframes"]["required"]),
        "transform": table(transform) + "\n\n" + table(DEFS["transform"]["anyOf"][1]["properties"]["look_at"]["properties"],
                                                     ["eye", "target"]),
        "material": table(DEFS["material"]["properties"], DEFS["material"]["required"]),
        "mesh": table(mesh["inline mesh"]["properties"], mesh["inline mesh"]["required"]) + "\n\n"
        + table(mesh["mesh from a USD file"]["properties"], mesh["mesh from a USD file"]["required"]) + "\n\n"
        + shape_table(),
        "instance": table(DEFS["instance"]["properties"], DEFS["instance"]["required"]),
        "light": light_table(),
        "shadow": table(DEFS["shadow"]["properties"]),
        "ies": table(DEFS["ies"]["properties"], DEFS["ies"]["required"]),
        "shadow_link": table(DEFS["shadow_link"]["properties"]),
        "light_link": table(DEFS["light_link"]["properties"]),
        "dome": table(DEFS["dome"]["properties"]),
        "camera": table(DEFS["camera"]["properties"], DEFS["camera"]["required"]),
        "render": table(DEFS["render"]["properties"]),
        "job": table(JOB["properties"], JOB["required"]) + "\n\nLight changes (`lights` values):\n\n"
        + table(JOB["properties"]["lights"]["additionalProperties"]["properties"]),
        "example": f"```json\n{example}\n```",
        "errors": error_example(),
    }


INPUTS_HEAD = """# Inputs

<!-- generated by docs/make_json_format.py from renderer/scene/inputs.py: do not edit -->

Every light, material and camera input Luces reads, one row each of the input table
(`renderer/scene/inputs.py`), which the USD reader and writer (`luces convert`), the JSON loader,
the schema checks and this page all follow. *USD* is the attribute on the prim (material inputs:
on the `UsdPreviewSurface` shader; a `luces:` name is a custom attribute); *JSON* the property
in a [JSON scene](json-format.md) (`shadow.x`, `ies.x`: in the light's `shadow`, `ies` object). *Lengths* (`m`)
are converted with the stage's `metersPerUnit`; negative ones keep their value. *Range* is what
the JSON schema allows; a USD value outside it is an *error* (the file is refused, with its
prim path) or is *clamped* into the range with a located warning, for the reason given.
Inputs marked *animatable* take time samples in USD and keyframes in JSON.

| USD | JSON | type | default | unit | applies to | range | outside the range | why |
|---|---|---|---|---|---|---|---|---|
"""


def _range(row: inputs.Input) -> str:
    if row.type == inputs.TOKEN:
        return "one of " + ", ".join(f"`{c}`" for c in row.choices)
    if row.type == inputs.BOOL:
        return "true or false"
    return row.range.text() if row.range.bounded else "any finite value"


def _beyond(row: inputs.Input) -> str:
    if row.type == inputs.BOOL or (row.type != inputs.TOKEN and not row.range.bounded):
        return "—"
    limits = [f"{name} {value:g}" for name, value in (("from", row.usd_min), ("up to", row.usd_max))
              if math.isfinite(value)]
    return f"clamped ({', '.join(limits)} in USD; error beyond)" if row.beyond == inputs.CLAMP and limits \
        else "clamped" if row.beyond == inputs.CLAMP else "error"


def inputs_doc() -> str:
    """docs/inputs.md: one line per row of the input table."""
    lines = []
    for row in inputs.INPUTS:
        kind = row.type + (f" (USD: {row.usd_type})" if row.usd_type else "") + (", animatable" if row.animated else "")
        kinds = "every light" if row.applies == inputs.ALL_LIGHTS else ", ".join(sorted(row.applies))
        lines.append(f"| `{row.usd}` | `{row.field}` | {kind} | `{json.dumps(row.default)}` | {row.unit or '—'} "
                     f"| {kinds} | {_range(row)} | {_beyond(row)} | {row.why} |")
    return INPUTS_HEAD + "\n".join(lines) + "\n"


def render(text: str) -> str:
    for name, body in sections().items():
        pattern = re.compile(rf"(<!-- generated: {name} -->\n).*?(<!-- end: {name} -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"{DOC}: no markers for '{name}'")
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/json-format.md is out of date")
    args = parser.parse_args()
    docs = {DOC: render(DOC.read_text()), INPUTS_DOC: inputs_doc()}
    if args.check:
        stale = [path for path, fresh in docs.items() if not path.is_file() or path.read_text() != fresh]
        for path in stale:
            print(f"{path} is out of date: run python docs/make_json_format.py", file=sys.stderr)
        return 1 if stale else 0
    for path, fresh in docs.items():
        path.write_text(fresh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
