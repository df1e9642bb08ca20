"""What each part of the main pass costs on this GL: the demo's main pass timed with one feature
taken out at a time, against the shipped shaders and the Lambert floor of render_bench.py, each
variant timed in turn with them (A B floor A B floor ...) on one context. It writes the
``shader-costs`` section of docs/BENCHMARKS.md (run: python benchmarks/shader_costs.py).

A variant is an edit of a temporary copy of shaders/ (the repository's files are never touched),
compiled through ``Renderer(shader_folder=...)``. Variants are measurements, not renderers: their
images are wrong on purpose. An edit whose text is no longer in the shaders stops the script, so
the table cannot silently time the shipped code under another name.
"""
from __future__ import annotations

import datetime
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import write_section  # noqa: E402
from benchmarks.render_bench import (SCENE, LambertFloor, demo_arguments, paired_ms,  # noqa: E402
                                     without_shadows)
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402

SURFACE, LIGHTS, SHADOWS = "surface.frag", "include/lights.glsl", "include/shadows.glsl"
Edit = tuple[str, str, str]  # (file under shaders/, text, replacement)

NO_FACET: Edit = (SURFACE, "vec3 n = normalize(dot(v_normal, v_normal) > 1e-8 ? v_normal : facet);",
                  "vec3 n = normalize(v_normal);")
NO_CONES: Edit = (LIGHTS, "#ifdef LIGHT_CONES", "#ifdef LUCES_NOT_DEFINED")
NO_SPECULAR: Edit = (SURFACE, "float lobe = specular_lobe(n_dot_l, n_dot_v, dot(to_light, to_eye), u_exponent);",
                     "float lobe = u_exponent;")
# The floor's loop inside the main program (light block, uniforms and all kept alive).
LAMBERT_IN_MAIN: Edit = (SURFACE, "void main() {", """void main() {
    vec3 n = normalize(v_normal);
    vec3 c = vec3(0.0);
    for (int i = 0; i < 4; ++i) {
        vec3 d = lights[i].position.xyz - v_position;
        float r2 = dot(d, d);
        c += lights[i].color_diffuse.rgb * max(dot(n, d * inversesqrt(r2)), 0.0) / r2;
    }
    out_color = vec4(c * u_kd / PI + u_eye + u_ks + u_exponent + u_emissive + u_ambient
                     + float(u_double_sided) + float(light_count.x), 1.0);
}
void shipped_main() {""")
VISIBILITY = "float shadow_visibility(int light, vec3 p, vec3 n, float n_dot_l) {"
TAP_ONLY: Edit = (SHADOWS, VISIBILITY, VISIBILITY + """
    return texture(u_shadow_compare, vec3(p.xz * 0.01 + 0.5, 0.5));
}
float shipped_visibility(int light, vec3 p, vec3 n, float n_dot_l) {""")
COHERENT_TAP: Edit = (SHADOWS, "    vec2 slope = receiver_slope(",
                      "    return texture(u_shadow_compare, vec3(q.xz * 0.01 + 0.5 + uv * 1e-6, depth));\n"
                      "    vec2 slope = receiver_slope(")
# The lookup cut short after the light-space position (clip), and after its NDC and bounds test.
AFTER_CLIP: Edit = (SHADOWS, "    vec3 ndc = clip.xyz * (1.0 / clip.w);  // one division, not three\n    if (clip.w",
                    "    return texture(u_shadow_compare, vec3(q.xz * 0.01 + 0.5 + clip.xy * 1e-6, "
                    "(clip.z + clip.w) * 1e-6));\n"
                    "    vec3 ndc = clip.xyz * (1.0 / clip.w);  // one division, not three\n    if (clip.w")
AFTER_BOUNDS: Edit = (SHADOWS, "    vec4 rect = tiles[t].rect;\n    vec2 uv = rect.xy",
                      "    return texture(u_shadow_compare, vec3(q.xz * 0.01 + 0.5 + ndc.xy * 1e-6, ndc.z));\n"
                      "    vec4 rect = tiles[t].rect;\n    vec2 uv = rect.xy")

PLAIN = [("spot cones off", [NO_CONES]), ("specular lobe off", [NO_SPECULAR]),
         ("facet fallback off", [NO_FACET]), ("cones, specular and facet off", [NO_CONES, NO_SPECULAR, NO_FACET]),
         ("the floor's 4-light Lambert, in the main program", [LAMBERT_IN_MAIN])]
SHADOWED = [("lookups: all the math, the tap at one coherent spot", [COHERENT_TAP]),
            ("lookups: normal offset and light-space position, then the coherent tap", [AFTER_CLIP]),
            ("lookups: ... and the tile's NDC and bounds test, then the coherent tap", [AFTER_BOUNDS]),
            ("lookups: no math, one tap at one coherent spot", [TAP_ONLY])]


def edited_shaders(folder: Path, edits: list[Edit]) -> Path:
    """A copy of shaders/ in ``folder`` with ``edits`` applied (each must match exactly once)."""
    target = folder / "shaders"
    shutil.rmtree(target, ignore_errors=True)
    shutil.copytree(ROOT / "shaders", target)
    for name, text, replacement in edits:
        path = target / name
        source = path.read_text()
        if source.count(text) != 1:
            raise SystemExit(f"shader_costs.py: {name} no longer holds {text!r} exactly once; update the variant")
        path.write_text(source.replace(text, replacement))
    return target


def timed_variants(ctx, variants: list[tuple[str, list[Edit]]], shadows: bool, width: int, height: int,
                   runs: int) -> list[tuple[str, float, float, float]]:
    """(name, variant ms, shipped ms, floor ms) for each variant, timed in turn with the shipped
    main pass and the floor."""
    def make(folder: Path | None) -> tuple[Renderer, object]:
        scene = renderer.load(SCENE)
        r = Renderer(scene if shadows else without_shadows(scene), RenderSettings(width, height), ctx, [1.0],
                     shader_folder=folder)
        return r, r.prepare(1.0)

    shipped, shipped_state = make(None)
    floor = LambertFloor(shipped)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, edits in variants:
            variant, state = make(edited_shaders(Path(tmp), edits))
            a, b, f = paired_ms([lambda: variant.draw_main(state), lambda: shipped.draw_main(shipped_state),
                                 lambda: floor.draw(shipped_state)], ctx, runs)
            rows.append((name, a, b, f))
            variant.release()
    shipped.release()
    return rows


def table(rows: list[tuple[str, float, float, float]], what: str) -> list[str]:
    lines = [f"| {what} | variant ms | shipped ms | floor ms | variant / floor | shipped / floor | variant / shipped |",
             "|---|---|---|---|---|---|---|"]
    for name, a, b, f in rows:
        lines.append(f"| {name} | {a:.1f} | {b:.1f} | {f:.1f} | {a / f:.2f} | {b / f:.2f} | {a / b:.3f} |")
    return lines


def bound_note(plain: list[tuple[str, float, float, float]]) -> list[str]:
    """What the rows say about render_bench.py's main / floor target of 1.5, in this run's numbers."""
    ratio = {name: (a / f, b / f) for name, a, b, f in plain}  # (variant, shipped) in floor units
    bare, shipped = ratio["cones, specular and facet off"]
    cones, specular = (ratio[name][1] - ratio[name][0] for name in ("spot cones off", "specular lobe off"))
    return [f"In this run the shipped pass is {shipped:.2f} x the floor, and {bare:.2f} x with the cones, the "
            f"specular lobe and the facet fallback all taken out: the target of 1.5 leaves {1.5 - bare:.2f} floor "
            f"units for the spot cones and the specular lobe, which the issue requires and which cost {cones:.2f} "
            f"and {specular:.2f} here.", ""]


def main() -> None:
    args = demo_arguments(__doc__, runs=15)
    ctx = create_context()
    plain = timed_variants(ctx, PLAIN, False, args.width, args.height, args.runs)
    shadowed = timed_variants(ctx, SHADOWED, True, args.width, args.height, args.runs)
    body = ["## What the main pass's parts cost", "",
            f"Made by `python benchmarks/shader_costs.py --width {args.width} --height {args.height} "
            f"--runs {args.runs}` on {datetime.date.today().isoformat()}; GL renderer: `{renderer_string(ctx)}`.", "",
            "The demo's main pass with one part taken out of a copy of the shaders, timed in turn with the shipped "
            "pass and the Lambert floor (medians). The variants render wrong images on purpose: they say what "
            "each part costs, which is what bounds the main / floor ratio. Shadows off:", "",
            *table(plain, "taken out"), "",
            "All four lights shadowed (the shipped column is then the shadowed main pass):", "",
            *table(shadowed, "lookups replaced by"), ""]
    body += bound_note(plain)
    write_section(Path(args.output), "shader-costs", "\n".join(body))
    print("\n".join(body))


if __name__ == "__main__":
    main()
