"""Writes docs/shaders.md's generated sections and renders its pictures (run: python
docs/make_shader_docs.py; --check exits 1 if the sections are stale, without rendering).

The sections come from the code: the hook table from renderer/usershaders/contract.py, the
fields of ``Surface`` and ``LightSample`` from shaders/include/contract.glsl, those of
``ShadowLookup`` from shaders/include/shadows.glsl, the light record from renderer/blocks.py,
and the uniform types from renderer/usershaders/uniforms.py and renderer/io/usd_shaders.py. The
pictures are the examples in examples/shaders/, each rendered by Luces at 480 x 270.
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.doc_sections import write_section  # noqa: E402
from renderer.blocks import LIGHT  # noqa: E402
from renderer.io.usd_shaders import USD_UNIFORM_TYPES as USD_TYPES  # noqa: E402
from renderer.usershaders.contract import HOOKS  # noqa: E402
from renderer.usershaders.uniforms import GLSL_TYPES  # noqa: E402

DOC = ROOT / "docs" / "shaders.md"
EXAMPLES = ROOT / "examples" / "shaders"
IMAGES = ROOT / "docs" / "images"
WIDTH, HEIGHT = 480, 270
_FIELD = re.compile(r"^\s*(\w+)\s+(\w+);\s*//\s*(.*)$")


def struct_fields(path: Path, name: str) -> list[tuple[str, str, str]]:
    """(type, name, comment) of each member of GLSL struct ``name`` in ``path``."""
    text = path.read_text()
    body = text.split(f"struct {name} {{", 1)[1].split("};", 1)[0]
    return [m.groups() for m in map(_FIELD.match, body.splitlines()) if m]


def hooks_table() -> str:
    lines = ["| hook (scene files) | binds to | the file defines | returns |", "|---|---|---|---|"]
    for hook in HOOKS.values():
        lines.append(f"| `{hook.kind}` | {hook.binds_to} | `{hook.signature}` | {hook.purpose} |")
    return "\n".join(lines)


def inputs_tables() -> str:
    parts = []
    for struct, path in (("Surface", "contract.glsl"), ("LightSample", "contract.glsl"), ("ShadowLookup", "shadows.glsl")):
        rows = "\n".join(f"| `{t} {n}` | {c} |" for t, n, c in struct_fields(ROOT / "shaders" / "include" / path, struct))
        parts.append(f"`{struct}` (shaders/include/{path}):\n\n| member | what it holds |\n|---|---|\n{rows}")
    light = "\n".join(f"| `{f.type} {f.name}` | {f.comment} |" for f in LIGHT.fields)
    parts.append("`lights[i]`, the light block's record (declared in renderer/blocks.py):\n\n"
                 f"| member | what it holds |\n|---|---|\n{light}")
    return "\n\n".join(parts)


def uniform_types_table() -> str:
    by_shape: dict[tuple[str, int], list[str]] = {}
    for usd, shape in USD_TYPES.items():
        by_shape.setdefault(shape, []).append(usd)
    lines = ["| GLSL uniform | USD attribute types | JSON value |", "|---|---|---|"]
    json_values = {"float": "a number", "int": "an integer", "bool": "true / false", "texture": "a string: the image file"}
    for glsl, (category, components) in GLSL_TYPES.items():
        usd = ", ".join(f"`{t}`" for t in by_shape.get((category, components), []))
        if category == "float":  # an int attribute feeds a float uniform too
            usd += ", " + ", ".join(f"`{t}`" for t in by_shape.get(("int", components), []))
        value = json_values[category] if components == 1 else f"a list of {components} numbers"
        lines.append(f"| `{glsl}` | {usd.strip(', ')} | {value} |")
    lines.append("| `T name[N]` (an array) | the array form (`float[]`, `color3f[]`, ...) of N elements | "
                 "a flat list of N x components numbers |")
    return "\n".join(lines)


SECTIONS = {"shader-hooks": hooks_table, "shader-inputs": inputs_tables, "shader-uniform-types": uniform_types_table}


def render_pictures() -> None:
    import renderer
    from renderer.frame_loop import Renderer, RenderSettings
    from renderer.gl.context import create_context
    from renderer.tools.tonemap import to_display, write_png

    sys.path.insert(0, str(EXAMPLES))
    import make_gobo

    make_gobo.build()
    ctx = create_context()

    def frame(path: Path, t: float = 1.0, **settings) -> np.ndarray:
        r = Renderer(renderer.load(path), RenderSettings(WIDTH, HEIGHT, **settings), ctx, [t])
        try:
            return r.frame(t)[..., :3]
        finally:
            r.release()

    toon = EXAMPLES / "toon.usda"
    pictures = {
        "shaders-toon.png": np.concatenate([frame(toon, 1.0), frame(toon, 3.0)], axis=1),
        "shaders-oren-nayar.png": frame(EXAMPLES / "oren_nayar.usda"),
        "shaders-gobo.png": frame(EXAMPLES / "gobo.usda"),
    }
    poisson = EXAMPLES / "poisson_filter.usda"
    with tempfile.TemporaryDirectory() as folder:  # the same scene with the built-in PCF filter
        pcf = Path(folder) / "pcf.usda"
        pcf.write_text(poisson.read_text().replace("uniform asset luces:shader:shadowFilter = @poisson_filter.glsl@", "")
                       .replace("float luces:shader:uniform:u_radius = 4", ""))
        pictures["shaders-poisson.png"] = np.concatenate([frame(pcf), frame(poisson)], axis=1)
    for name, image in pictures.items():
        write_png(IMAGES / name, to_display(image, exposure=0.5))
        print(f"wrote {IMAGES / name}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a generated section is stale")
    args = parser.parse_args(argv)
    text = DOC.read_text()
    stale = []
    for name, make in SECTIONS.items():
        body = make()
        if f"<!-- {name}:begin -->\n{body}\n<!-- {name}:end -->" not in text:
            stale.append(name)
            if not args.check:
                write_section(DOC, name, body, must_exist=True)
    if args.check:
        if stale:
            print(f"{DOC} is out of date ({', '.join(stale)}): run python docs/make_shader_docs.py", file=sys.stderr)
        return 1 if stale else 0
    render_pictures()
    return 0


if __name__ == "__main__":
    sys.exit(main())
