"""Print the render plan: lights, shader variant, per-frame passes, memory, and what was left out.

Nothing is rendered and no GL context is opened.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console

from ..frames import frame_label, outside_range_warning
from .job import add_scene_arguments, job_frames, job_settings

console = Console()  # the plan is the command's output: stdout, so `luces inspect s > plan.txt` works


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene file (.usda/.usdc/.usdz/.json)")
    parser.add_argument("--frames", help="frames to plan, default the scene's whole range")
    parser.add_argument("--camera", help="camera prim path")
    parser.add_argument("--width", type=int, help="image width (default: the JSON file's, else 1280)")
    parser.add_argument("--height", type=int, help="image height (default: the JSON file's, else 720)")
    parser.add_argument("--aov", action="append", default=[], choices=["shadow"])
    parser.add_argument("--json", action="store_true", help="stable JSON for pipelines")
    parser.add_argument("--strict", action="store_true",
                        help="USD composition errors (missing sublayers, references, payloads; cycles) are errors")
    add_scene_arguments(parser)


def _mib(n: int) -> str:
    return f"{n / 2**20:.1f} MiB"


def run(args: argparse.Namespace) -> int:
    import renderer
    from ..plan import make_plan, plan_report
    from ..usershaders.report import user_shader_report

    scene, from_file = renderer.load_with_settings(args.scene, camera=args.camera, strict=args.strict,
                                                   default_light=args.default_light)
    frames = job_frames(scene, args.frames, from_file)
    settings = job_settings(scene, from_file, width=args.width, height=args.height, camera=args.camera,
                            aovs=tuple(args.aov) or None, shader_paths=tuple(args.shader_path),
                            exposure=args.exposure, supersample=args.supersample, msaa=args.msaa,
                            msaa_filter=args.msaa_filter)
    plan = make_plan(scene, frames, settings.plan_settings(), scene.camera(settings.camera))
    report = plan_report(plan, scene)
    report["user_shaders"] = user_shader_report(scene, tuple(Path(p) for p in settings.shader_paths),
                                                settings.shader_remap)
    note = outside_range_warning(frames, scene.start, scene.end)
    report["warnings"] = list(scene.warnings) + report["warnings"] + ([note] if note else [])
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
        return 0
    def out(text: str, **kwargs) -> None:
        console.print(text, soft_wrap=True, **kwargs)

    out(f"[bold]{scene.source}[/]  frames {frame_label(frames[0])}..{frame_label(frames[-1])} ({len(frames)})")
    out("[bold]lights[/]")
    for light in report["lights"]:
        shadow = light.get("shadow")
        detail = (f"shadow {shadow['map']} {shadow['resolution']}px x{shadow['tiles']} {shadow['filter']}"
                  if shadow else "no shadow")
        if shadow and shadow.get("cascades", 1) > 1:
            detail += f", {shadow['cascades']} cascades"
        if "ies" in light:
            detail += f"; IES {light['ies']['summary']}"
        out(f"  {light['path']:<40} {light['kind']:<8}{' spot' if light['spot'] else ''}"
            f"{' animated' if light['animated'] else ''}  {detail}", highlight=False)
    for shader in report["user_shaders"]:
        uniforms = ", ".join(f"{u['type']} {name}{' (animated)' if u['animated'] else ''}"
                             for name, u in shader["uniforms"].items()) or "no uniforms"
        out(f"[bold]user {shader['kind']} shader[/] {shader['file']} at {shader['bound_at']}: {uniforms}",
            highlight=False)
    out("[bold]shader variant[/] " + " ".join(f"{k}={v}" if v != "" else k for k, v in report["variant"].items()),
        highlight=False)
    out("[bold]per frame[/]")
    for f in report["frames"]:
        out(f"  {frame_label(f['time']):>5}: {len(f['lights_on'])} lights on; shadow maps drawn "
            f"{len(f['shadow_renders'])}, reused {len(f['shadow_reuses'])}", highlight=False)
    t = report["totals"]
    out(f"[bold]totals[/] shadow maps drawn {t['shadow_renders']} ({t['shadow_tiles_drawn']} tiles), "
        f"reused {t['shadow_reuses']}")
    aa = report["antialiasing"]
    msaa = f", MSAA {aa['msaa']}x ({aa['msaa_filter']} resolve)" if aa["msaa"] > 1 else ", no MSAA"
    out(f"[bold]antialiasing[/] supersample {aa['supersample']}x{aa['supersample']}{msaa}: "
        f"{aa['shaded_samples_per_pixel']} shaded, {aa['coverage_samples_per_pixel']} coverage samples per pixel; "
        f"main-pass targets {_mib(aa['target_bytes'])}", highlight=False)
    mem = report["memory_bytes"]
    out("[bold]memory[/] " + ", ".join(f"{k} {_mib(v)}" for k, v in mem.items()) + f"; total {_mib(sum(mem.values()))}")
    for item in report["left_out"]:
        out(f"[bold]left out[/] {item}", highlight=False)
    for item in report["warnings"]:
        out(f"[yellow]warning:[/] {item}", highlight=False)
    return 0
