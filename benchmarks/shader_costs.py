"""What each part of the main pass costs on this GL: the demo's main pass timed with one feature
taken out at a time, against the shipped shaders and the Lambert floor of render_bench.py, each
variant timed in turn with them (A B floor A B floor ...) on one context; and the demo with the
lamp's shadow as PCSS, its taps in the loops a spot's keep against the shipped straight-line
ones (shaders/filters/pcss.glsl). It writes the
``shader-costs`` section of docs/BENCHMARKS.md (run: python benchmarks/shader_costs.py).

A variant is an edit of a temporary copy of shaders/ (the repository's files are never touched),
compiled through ``Renderer(shader_folder=...)``. Variants are measurements, not renderers: their
images are wrong on purpose. An edit whose text is no longer in the shaders stops the script, so
the table cannot silently time the shipped code under another name. A variant takes code out or
replaces it; it never returns early, since a CPU rasterizer runs the code after a return anyway,
masked (a lookup cut short so timed slower than the whole lookup).
"""
from __future__ import annotations

import datetime
import shutil
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from benchmarks.doc_sections import write_section  # noqa: E402
from benchmarks.render_bench import (SCENE, LambertFloor, demo_arguments, paired_ms,  # noqa: E402
                                     without_shadows)
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402

SURFACE, LIGHTS = "surface.frag", "include/lights.glsl"
COMMON, BLINN_PHONG, PCSS = "include/common.glsl", "models/blinn_phong.glsl", "filters/pcss.glsl"
Edit = tuple[str, str, str]  # (file under shaders/, text, replacement)

NO_FACET: Edit = (COMMON, "return normalize(dot(normal, normal) > 1e-8 ? normal : facet);",
                  "return normalize(normal);")
NO_CONES: Edit = (LIGHTS, "#ifdef LIGHT_CONES", "#ifdef LUCES_NOT_DEFINED")
NO_SPECULAR: Edit = (BLINN_PHONG, "float lobe = blinn_phong_lobe(l.n_dot_l, s.n_dot_v, dot(l.to_light, s.to_eye), s.exponent);",
                     "float lobe = s.exponent;")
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
# PCSS's taps in the do-while loops a spot's or a wider kernel's take (shaders/filters/pcss.glsl).
PCSS_LOOPS: Edit = (PCSS, "float luces_shadow_filter(ShadowLookup s) {",
                    "#undef SHADOW_PCSS_UNROLLED\nfloat luces_shadow_filter(ShadowLookup s) {")

PLAIN = [("spot cones off", [NO_CONES]), ("specular lobe off", [NO_SPECULAR]),
         ("facet fallback off", [NO_FACET]), ("cones, specular and facet off", [NO_CONES, NO_SPECULAR, NO_FACET]),
         ("the floor's 4-light Lambert, in the main program", [LAMBERT_IN_MAIN])]
LAMP_PCSS = [("the lamp's PCSS taps in loops", [PCSS_LOOPS])]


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


def lamp_pcss(scene):
    """The demo with the orbiting lamp's shadow drawn by PCSS (its six cube faces cover every pixel)."""
    for light in scene.lights:
        if light.path.endswith("/Lamp"):
            light.shadow = replace(light.shadow, filter="pcss")
    return scene


def timed_variants(ctx, variants: list[tuple[str, list[Edit]]], scene_of: Callable, width: int, height: int,
                   runs: int) -> list[tuple[str, float, float, float]]:
    """(name, variant ms, shipped ms, floor ms) for each variant, timed in turn with the shipped
    main pass and the floor, on the demo as ``scene_of`` makes it."""
    def make(folder: Path | None) -> tuple[Renderer, object]:
        r = Renderer(scene_of(renderer.load(SCENE)), RenderSettings(width, height), ctx, [1.0],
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


def main() -> None:
    args = demo_arguments(__doc__, runs=15)
    ctx = create_context()
    plain = timed_variants(ctx, PLAIN, without_shadows, args.width, args.height, args.runs)
    pcss = timed_variants(ctx, LAMP_PCSS, lamp_pcss, args.width, args.height, args.runs)
    body = ["## What the main pass's parts cost", "",
            f"Made by `python benchmarks/shader_costs.py --width {args.width} --height {args.height} "
            f"--runs {args.runs}` on {datetime.date.today().isoformat()}; GL renderer: `{renderer_string(ctx)}`.", "",
            "The demo's main pass with one part taken out of a copy of the shaders, timed in turn with the shipped "
            "pass and the Lambert floor (medians). The variants render wrong images on purpose: they say what "
            "each part costs. Shadows off:", "",
            *table(plain, "taken out"), "",
            "The lamp's shadow as PCSS (the shipped column: its 16 search and 32 compare taps in straight-line "
            "code, `SHADOW_PCSS_UNROLLED`), against the same taps in do-while loops:", "",
            *table(pcss, "PCSS taps"), ""]
    write_section(Path(args.output), "shader-costs", "\n".join(body))
    print("\n".join(body))


if __name__ == "__main__":
    main()
