"""Preview a scene (a fast, small render) or an existing EXR sequence as PNG, sheet, GIF or terminal image.

SOURCE is a scene (.usda/.usdc/.usdz/.json) or images (shot.####.exr, a folder, one file). Without
--frames a scene previews its first frame and a sequence its first file; --sheet and --animate take
all frames of a sequence. Tone mapping: 2^exposure, then a filmic curve (default) or a plain sRGB clamp.
"""
from __future__ import annotations

import argparse
import shutil
import sys

from ..frames import expand_pattern, frame_label, parse_frames
from ..tools.preview import (PREVIEW_SHADOW_RESOLUTION, PREVIEW_WIDTH, contact_sheet, is_scene, read_frames,
                       render_frames, terminal_display, terminal_image, write_animation)
from ..tools.tonemap import CURVES, to_display, write_png


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", help="scene file, or image sequence / folder / image")
    parser.add_argument("-o", "--output", help="file to write (a #### pattern for several frames); default "
                        "preview.png, preview.####.png, sheet.png or preview.gif; none with only --term")
    parser.add_argument("--frames", help="frames to preview: 1:48, 1:48x2 or 1,5,9")
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--sheet", action="store_true", help="one contact sheet of all frames, labelled")
    kind.add_argument("--animate", action="store_true", help="an animated GIF of all frames")
    parser.add_argument("--term", action="store_true", help="draw in the terminal (24-bit colour half blocks)")
    parser.add_argument("--term-width", type=int, metavar="COLS",
                        help="terminal image width in characters (default: the terminal's)")
    parser.add_argument("--exposure", type=float, default=0.0, metavar="EV", help="scale by 2^EV first")
    parser.add_argument("--curve", choices=CURVES, default="filmic", help="tone curve (default filmic)")
    parser.add_argument("--width", type=int, default=PREVIEW_WIDTH, help="render width of scenes (default %(default)s)")
    parser.add_argument("--height", type=int, help="render height of scenes (default: from the camera aperture)")
    parser.add_argument("--shadow-resolution", type=int, default=PREVIEW_SHADOW_RESOLUTION,
                        help="shadow-map size of scene renders (default %(default)s)")
    parser.add_argument("--camera", help="camera prim path of scenes")
    parser.add_argument("--columns", type=int, help="contact sheet columns (default: near square)")
    parser.add_argument("--tile", type=int, default=256, metavar="PX", help="contact sheet tile width")
    parser.add_argument("--fps", type=float, help="animation frame rate (default: the scene's, else 24)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    frames = parse_frames(args.frames) if args.frames else None
    if is_scene(args.source):
        images, fps = render_frames(args.source, frames, args.sheet or args.animate, width=args.width,
                                    height=args.height, shadow_resolution=args.shadow_resolution,
                                    camera=args.camera, show_progress=not args.quiet)
    else:
        images, fps = read_frames(args.source, frames, everything=args.sheet or args.animate,
                                  show_progress=not args.quiet)
    fps = args.fps or fps
    columns = args.term_width or shutil.get_terminal_size((80, 24)).columns
    written = []
    if args.sheet:
        sheet = contact_sheet(images, tile_width=args.tile, columns=args.columns, exposure=args.exposure,
                              curve=args.curve)
        if args.output or not args.term:
            written.append(args.output or "sheet.png")
            write_png(written[-1], sheet)
        if args.term:
            sys.stdout.write(terminal_display(sheet, columns))
        return _report(written, args.quiet)
    if args.animate and (args.output or not args.term):
        written.append(args.output or "preview.gif")
        write_animation(written[-1], [to_display(rgb, args.exposure, args.curve) for rgb in images.values()], fps)
    elif not args.animate and (args.output or not args.term):
        pattern = args.output or ("preview.png" if len(images) == 1 else "preview.####.png")
        for frame, rgb in images.items():
            numbered = frame is not None and ("#" in pattern or "%" in pattern)
            path = str(expand_pattern(pattern, frame)) if len(images) > 1 or numbered else pattern
            write_png(path, to_display(rgb, args.exposure, args.curve))
            written.append(path)
    if args.term:
        for frame, rgb in images.items():
            if len(images) > 1:
                print(f"frame {frame_label(frame)}")
            sys.stdout.write(terminal_image(rgb, columns, args.exposure, args.curve))
    return _report(written, args.quiet)


def _report(written: list[str], quiet: bool) -> int:
    if written and not quiet:
        shown = written if len(written) <= 3 else written[:2] + ["...", written[-1]]
        print(f"wrote {len(written)} file{'s' * (len(written) != 1)}: {' '.join(shown)}", file=sys.stderr)
    return 0
