"""Times a textured scene; writes the textures section of docs/BENCHMARKS.md (between
<!-- textures:begin --> and <!-- textures:end -->; run: python benchmarks/texture_bench.py).

The scene: 20 quads in a 5 x 4 grid, each with its own UsdPreviewSurface whose diffuseColor reads
its own 2048 x 2048 sRGB PNG (made here, in a temporary folder, with OpenImageIO: a different
pattern each, so the content hashes differ), under a distant light and a constant dome. Reports
the setup (load, plan, compile), the texture upload (read, decode, mipmap, upload: on the first
frame), the texture memory the plan states and the cache holds, and the median ms per frame of
the frames after the first.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import made_by, write_section  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.gl.context import create_context, renderer_string  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402

DOCS = ROOT / "docs" / "BENCHMARKS.md"
MATERIALS = 20


def write_texture(path: Path, side: int, k: int) -> None:
    y, x = np.mgrid[0:side, 0:side].astype(np.float32) / side
    rgb = np.stack([0.5 + 0.5 * np.sin((k + 3) * 6.0 * x), 0.5 + 0.5 * np.cos((k + 2) * 5.0 * y),
                    np.full_like(x, k / MATERIALS)], axis=-1)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(side, side, 3, oiio.UINT8))
    out.write_image(np.ascontiguousarray(rgb))
    out.close()


def stage_text(side: int, folder: Path) -> str:
    prims = []
    for k in range(MATERIALS):
        write_texture(folder / f"tex{k}.png", side, k)
        x, z = (k % 5) * 2.2 - 4.4, (k // 5) * 2.2 - 3.3
        prims.append(f'''def Mesh "Quad{k}" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    point3f[] points = [({x - 1}, 0, {z + 1}), ({x + 1}, 0, {z + 1}), ({x + 1}, 0, {z - 1}), ({x - 1}, 0, {z - 1})]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
    rel material:binding = </Mat{k}>
}}
def Material "Mat{k}"
{{
    token outputs:surface.connect = </Mat{k}/S.outputs:surface>
    def Shader "S"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </Mat{k}/Tex.outputs:rgb>
        token outputs:surface
    }}
    def Shader "St"
    {{
        uniform token info:id = "UsdPrimvarReader_float2"
        string inputs:varname = "st"
        float2 outputs:result
    }}
    def Shader "Tex"
    {{
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @tex{k}.png@
        float2 inputs:st.connect = </Mat{k}/St.outputs:result>
        float3 outputs:rgb
    }}
}}''')
    return "#usda 1.0\n(\n    upAxis = \"Y\"\n    metersPerUnit = 1\n)\n" + "\n".join(prims) + '''
def DistantLight "Sun"
{
    float inputs:intensity = 2
    double3 xformOp:rotateXYZ = (-60, 20, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def DomeLight "Sky"
{
    float inputs:intensity = 0.3
}
def Camera "Cam"
{
    float focalLength = 24
    double3 xformOp:translate = (0, 9, 7)
    double3 xformOp:rotateXYZ = (-52, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=2048, help="texture size (default 2048)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--no-write", action="store_true", help="print, do not update docs/BENCHMARKS.md")
    args = parser.parse_args()
    ctx = create_context()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "textured.usda"
        path.write_text(stage_text(args.side, Path(folder)))
        t0 = time.perf_counter()
        scene = load_usd(path)
        t1 = time.perf_counter()
        renderer = Renderer(scene, RenderSettings(width=args.width, height=args.height), ctx=ctx)
        t2 = time.perf_counter()
        times = []
        for _ in range(args.frames + 1):
            start = time.perf_counter()
            renderer.frame(scene.start)
            ctx.finish()
            times.append((time.perf_counter() - start) * 1e3)
        cache = renderer.main_pass.textures
    rows = [("materials, each with its own texture", f"{MATERIALS} x {args.side}x{args.side} sRGB PNG"),
            ("load (USD, texture headers, content hashes) ms", f"{(t1 - t0) * 1e3:.0f}"),
            ("renderer setup (plan, compile, geometry) ms", f"{(t2 - t1) * 1e3:.0f}"),
            ("texture upload (read, decode, resize, mipmap, upload; first frame) ms", f"{cache.upload_seconds * 1e3:.0f}"),
            ("first frame ms (upload included)", f"{times[0]:.0f}"),
            (f"ms per frame after it (median of {args.frames})", f"{statistics.median(times[1:]):.1f}"),
            ("texture memory, planned / held (MiB)",
             f"{renderer.plan.memory['textures'] / 2**20:.1f} / {cache.resident_bytes / 2**20:.1f}"),
            ("texture budget (MiB)", f"{RenderSettings().texture_budget_mib}")]
    table = "\n".join(f"| {a} | {b} |" for a, b in rows)
    command = "python benchmarks/texture_bench.py" + ("" if args.side == 2048 else f" --side {args.side}")
    body = (f"## Textured scene (20 materials, 2k textures)\n\n"
            f"{made_by(command, (args.width, args.height), renderer_string(ctx))}\n\n"
            f"| what | value |\n|---|---|\n{table}\n\nsRGB images are held as half floats (8 bytes a texel, "
            "docs/textures.md says why), so the 20 images take 4/3 x 20 x 32 MiB with their mip chains.\n")
    print(body)
    if not args.no_write:
        write_section(DOCS, "textures", body)
    ctx.release()


if __name__ == "__main__":
    main()
