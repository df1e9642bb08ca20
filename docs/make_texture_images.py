"""docs/images/textured_crate.png: a textured scene in the style of the OpenUSD "simple shading"
tutorial and the USD-WG assets (UsdPreviewSurface with UsdUVTexture, UsdPrimvarReader_float2 of
"st", UsdTransform2d on a tiled floor): a crate with diffuse, roughness and a tangent-space normal
map, on a repeated checker floor, lit by a sun and a sky. Textures are made here, into a temporary
folder, with OpenImageIO.

    python docs/make_texture_images.py
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.tools.tonemap import to_display, write_png

OUT = Path(__file__).parent / "images" / "textured_crate.png"
N = 256


def write(path: Path, pixels: np.ndarray) -> str:
    pixels = np.ascontiguousarray(np.clip(pixels, 0.0, 1.0), dtype=np.float32)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], oiio.UINT8))
    out.write_image(pixels)
    out.close()
    return path.name


def crate_textures(folder: Path) -> dict[str, str]:
    """Planks with grain (sRGB diffuse), rougher gaps (raw roughness) and grooves (normal map)."""
    y, x = np.mgrid[0:N, 0:N] / N
    plank = np.floor(y * 4)
    gap = np.minimum(np.abs(y * 4 - np.round(y * 4)), 1.0) < 0.04
    frame = (np.minimum(np.minimum(x, 1 - x), np.minimum(y, 1 - y)) < 0.07)
    grain = 0.5 + 0.5 * np.sin(40 * x + 6 * np.sin(9 * y + plank) + plank * 2.0)
    base = np.stack([0.55 + 0.15 * grain, 0.36 + 0.1 * grain, 0.18 + 0.05 * grain], axis=-1)
    base = np.where(frame[..., None], base * 0.7, base)
    base = np.where(gap[..., None], base * 0.35, base)
    rough = np.where(gap, 0.95, 0.55 - 0.15 * grain)[..., None]
    height = np.where(gap | frame, 0.0, 1.0) - 0.05 * grain
    dy, dx = np.gradient(-height)  # rows run top-down in the file: +v is -row
    normal = np.stack([dx * 6.0, -dy * 6.0, np.ones_like(dx)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    return {"diffuse": write(folder / "crate_diffuse.png", base), "rough": write(folder / "crate_rough.png", rough),
            "normal": write(folder / "crate_normal.png", normal * 0.5 + 0.5),
            "floor": write(folder / "floor.png", np.where(((np.floor(x * 2) + np.floor(y * 2)) % 2)[..., None] > 0,
                                                          [0.75, 0.74, 0.7], [0.25, 0.27, 0.3]))}


def texture(name: str, file: str, output: str, *lines: str, reader: str = "/Looks/{m}/st") -> str:
    out_type = "float3" if output == "rgb" else "float"
    body = "\n".join(f"            {line}" for line in lines)
    return f'''        def Shader "{name}"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @{file}@
            float2 inputs:st.connect = <{reader}.outputs:result>
{body}
            {out_type} outputs:{output}
        }}'''


def stage_text(tex: dict[str, str]) -> str:
    cube_points, counts, indices, st = [], [], [], []
    faces = [((1, 0, 0), (0, 0, -1)), ((-1, 0, 0), (0, 0, 1)), ((0, 1, 0), (1, 0, 0)), ((0, -1, 0), (1, 0, 0)),
             ((0, 0, 1), (1, 0, 0)), ((0, 0, -1), (-1, 0, 0))]
    for normal, u_axis in faces:
        n, u = np.array(normal, float), np.array(u_axis, float)
        v = np.cross(n, u)
        for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            cube_points.append(tuple(0.5 * (n + du * u + dv * v) + (0.0, 0.5, 0.0)))
            st.append(((du + 1) / 2, (dv + 1) / 2))
        counts.append(4)
        indices.extend(range(len(cube_points) - 4, len(cube_points)))
    fmt = ", ".join
    return f'''#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)

def Xform "World"
{{
    def Mesh "Crate" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        point3f[] points = [{fmt(f"({p[0]}, {p[1]}, {p[2]})" for p in cube_points)}]
        int[] faceVertexCounts = {counts}
        int[] faceVertexIndices = {indices}
        texCoord2f[] primvars:st = [{fmt(f"({a}, {b})" for a, b in st)}] (
            interpolation = "faceVarying"
        )
        uniform token subdivisionScheme = "none"
        double3 xformOp:rotateXYZ = (0, 30, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
        rel material:binding = </Looks/Crate>
    }}
    def Mesh "Floor" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        point3f[] points = [(-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        texCoord2f[] primvars:st = [(0, 1), (0, 0), (1, 0), (1, 1)] (
            interpolation = "vertex"
        )
        uniform token subdivisionScheme = "none"
        rel material:binding = </Looks/Floor>
    }}
}}

def Scope "Looks"
{{
    def Material "Crate"
    {{
        token outputs:surface.connect = </Looks/Crate/Surface.outputs:surface>
        def Shader "Surface"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Crate/Diffuse.outputs:rgb>
            float inputs:roughness.connect = </Looks/Crate/Roughness.outputs:r>
            normal3f inputs:normal.connect = </Looks/Crate/Normal.outputs:rgb>
            token outputs:surface
        }}
        def Shader "st"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
{texture("Diffuse", tex["diffuse"], "rgb", 'token inputs:sourceColorSpace = "sRGB"', reader="/Looks/Crate/st")}
{texture("Roughness", tex["rough"], "r", 'token inputs:sourceColorSpace = "raw"', reader="/Looks/Crate/st")}
{texture("Normal", tex["normal"], "rgb", 'token inputs:sourceColorSpace = "raw"',
         "float4 inputs:scale = (2, 2, 2, 1)", "float4 inputs:bias = (-1, -1, -1, 0)", reader="/Looks/Crate/st")}
    }}
    def Material "Floor"
    {{
        token outputs:surface.connect = </Looks/Floor/Surface.outputs:surface>
        def Shader "Surface"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Floor/Diffuse.outputs:rgb>
            float inputs:roughness = 0.8
            token outputs:surface
        }}
        def Shader "st"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
        def Shader "Tiling"
        {{
            uniform token info:id = "UsdTransform2d"
            float2 inputs:in.connect = </Looks/Floor/st.outputs:result>
            float2 inputs:scale = (4, 4)
            float inputs:rotation = 15
            float2 outputs:result
        }}
{texture("Diffuse", tex["floor"], "rgb", 'token inputs:wrapS = "repeat"', 'token inputs:wrapT = "repeat"',
         reader="/Looks/Floor/Tiling")}
    }}
}}

def DistantLight "Sun"
{{
    float inputs:intensity = 3
    float inputs:angle = 1
    double3 xformOp:rotateXYZ = (-50, 35, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}

def DomeLight "Sky"
{{
    float inputs:intensity = 0.35
    color3f inputs:color = (0.7, 0.8, 1.0)
}}

def Camera "Camera"
{{
    float focalLength = 30
    float horizontalAperture = 36
    float verticalAperture = 24
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 2.2, 3.6)
    double3 xformOp:rotateXYZ = (-25, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
'''


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "crate.usda"
        path.write_text(stage_text(crate_textures(Path(folder))))
        scene = load_usd(path)
        for warning in scene.warnings:
            print("warning:", warning)
        renderer = Renderer(scene, RenderSettings(width=480, height=320, half=False, supersample=2))
        pixels = renderer.frame(scene.start)
    write_png(OUT, to_display(pixels[..., :3]))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
