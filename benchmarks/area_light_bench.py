"""What area lights cost on the demo: writes the '## Area lights' section of docs/BENCHMARKS.md
(run: python benchmarks/area_light_bench.py [--width 1280 --height 720 --runs 9]).

scenes/courtyard.usda with its two spots (SphereLights of radius 0.1 m, 25 degree cones) shaded
three ways: as points (treatAsPoint), as the sphere areas they are, and replaced by 1 m square
RectLights (same transform, cone, intensity and normalize); the orbiting lamp is a point
(treatAsPoint) in all of them, so the first compiles no area-light code at all. Reports the main pass and its ratio
to render_bench's trivial 4-light Lambert floor (the same triangles), with shadows off and on
(the maps drawn once before; the main pass reads them), and the area-light cost per light: the
main-pass difference to the point path over the two lights. Every number is a median of
``--runs`` timings taken in turn (A B C A B C ...) on one GL context, so load from other
processes on a shared machine falls on all of them alike.
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import renderer  # noqa: E402
from benchmarks.doc_sections import made_by, write_section  # noqa: E402
from render_bench import SCENE, LambertFloor, demo_arguments, paired_ms, without_shadows  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.scene.model import RECT, _const  # noqa: E402

SPOTS = ("/World/Lights/SpotLeft", "/World/Lights/SpotRight")
VARIANTS = ("spots as points (treatAsPoint)", "spots as sphere areas (r 0.1 m, as authored)",
            "spots replaced by 1 m RectLights", "1 m RectLights, PCSS shadows")


def demo(variant: str, shadows: bool):
    scene = renderer.load(SCENE)
    for light in scene.lights:
        if light.path not in SPOTS:
            light.treat_as_point = True  # the orbiting lamp (the sun and the dome are not area lights)
            continue
        if variant.startswith("spots as points"):
            light.treat_as_point = True
        elif "RectLights" in variant:
            light.kind, light.width, light.height = RECT, _const(1.0), _const(1.0)
            if "PCSS" in variant:
                light.shadow = replace(light.shadow, filter="pcss")
    return scene if shadows else without_shadows(scene)


def main() -> None:
    args = demo_arguments(__doc__.splitlines()[0], runs=9)
    ctx = create_context()
    rows = []
    for shadows in (False, True):
        variants = VARIANTS if shadows else VARIANTS[:3]
        renderers = [Renderer(demo(v, shadows), RenderSettings(args.width, args.height), ctx, [1.0]) for v in variants]
        states = [r.prepare(1.0) for r in renderers]
        floor = LambertFloor(renderers[0])
        passes = [lambda r=r, s=s: r.draw_main(s) for r, s in zip(renderers, states)]
        *mains, floor_ms = paired_ms(passes + [lambda: floor.draw(states[0])], ctx, args.runs)
        for k, (variant, ms) in enumerate(zip(variants, mains)):
            per_light = f"{(ms - mains[0]) / len(SPOTS):+.1f}" if k else "—"
            rows.append(f"| {variant} | {'on' if shadows else 'off'} | {ms:.1f} | {ms / floor_ms:.2f} | {per_light} |")
        rows.append(f"| (floor: trivial 4-light Lambert, same triangles) | {'on' if shadows else 'off'} | "
                    f"{floor_ms:.1f} | 1.00 | |")
        for r in renderers:
            r.release()
    command = f"python benchmarks/area_light_bench.py --width {args.width} --height {args.height} --runs {args.runs}"
    body = "\n".join([
        "## Area lights (demo courtyard, its two spots as areas)", "",
        made_by(command, (args.width, args.height), renderer_string(ctx)) + " Main pass only, median of "
        f"{args.runs} runs taken in turn; per light: the difference to the point path over the 2 spots.", "",
        "| spots | shadows | main pass ms | main / floor | ms per area light vs point |", "|---|---|---|---|---|",
        *rows])
    write_section(Path(args.output), "area-lights", body)
    print(body)


if __name__ == "__main__":
    main()
