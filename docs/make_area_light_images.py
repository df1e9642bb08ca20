"""The area-light pictures of docs/radiometry.md ("Area light pictures"):

- docs/images/area-highlights.png: spheres of roughness 0.1, 0.2, 0.35 and 0.5 under one 2.4 x 0.6 m
  RectLight: the highlight takes the light's rectangular shape on the smooth ones and blurs out.
- docs/images/shader-ball.png: scenes/shader_ball.usda (five RectLights, PCSS), Luces on the left,
  the ray-cast reference (area-sampled, renderer/reference/area.py) on the right.
- docs/images/light-linking.png: three spheres under a white rect light that lights them all, a red
  one linked to the middle sphere only (collection:lightLink includeRoot 0, includes) and a blue
  one that excludes it.
- docs/images/mesh-lights.png: MeshLightAPI geometry (renderer/lighting/mesh_lights.py): a glowing
  sphere and a glowing card beside a grey box, each lighting the floor and casting its shadows.

Stages are written as .usda text into a temporary folder; the pictures and the shader ball's error
go between <!-- area-light-images:begin --> and <!-- area-light-images:end --> of docs/radiometry.md.
Run: python docs/make_area_light_images.py
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.doc_sections import write_section  # noqa: E402
from benchmarks.shadow_quality import relative_rmse  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.io.usd import load_usd  # noqa: E402
from renderer.reference import render as reference  # noqa: E402
from renderer.scene.camera import look_at  # noqa: E402
from renderer.tools.tonemap import to_display, write_png  # noqa: E402

IMAGES = ROOT / "docs" / "images"
BALL_SIZE = 256  # the reference's side (it is slow); Luces renders the same size


def matrix(m: np.ndarray) -> str:
    rows = ", ".join("(" + ", ".join(repr(float(v)) for v in row) + ")" for row in m.T)
    return f"matrix4d xformOp:transform = ({rows})\n        uniform token[] xformOpOrder = [\"xformOp:transform\"]"


def look(material: str, diffuse, specular, roughness: float) -> str:
    return f'''def Material "{material}"
{{
    token outputs:surface.connect = </{material}/S.outputs:surface>
    def Shader "S"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = {tuple(diffuse)}
        color3f inputs:specularColor = {tuple(specular)}
        float inputs:roughness = {roughness}
        int inputs:useSpecularWorkflow = 1
        token outputs:surface
    }}
}}
'''


def sphere(path: str, centre, radius: float, material: str) -> str:
    return f'''def Sphere "{path}" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    double radius = {radius}
    double3 xformOp:translate = {tuple(centre)}
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </{material}>
}}
'''


def floor(material: str, size: float = 20.0) -> str:
    s = size / 2
    return f'''def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    point3f[] points = [(-{s}, 0, {s}), ({s}, 0, {s}), ({s}, 0, -{s}), (-{s}, 0, -{s})]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    uniform token subdivisionScheme = "none"
    rel material:binding = </{material}>
}}
'''


def rect(path: str, eye, target, width: float, height: float, intensity: float, color=(1.0, 1.0, 1.0),
         extra: str = "", schemas: str = "") -> str:
    meta = f' (prepend apiSchemas = [{schemas}])' if schemas else ""
    return f'''def RectLight "{path}"{meta}
{{
    float inputs:width = {width}
    float inputs:height = {height}
    float inputs:intensity = {intensity}
    color3f inputs:color = {tuple(color)}
    uniform token luces:shadow:filter = "pcss"
    {extra}
    {matrix(look_at(eye, target))}
}}
'''


def camera(eye, target, aspect: float, vertical: float = 20.0) -> str:
    return f'''def Camera "Camera"
{{
    float focalLength = 35
    float horizontalAperture = {vertical * aspect}
    float verticalAperture = {vertical}
    float2 clippingRange = (0.05, 100)
    {matrix(look_at(eye, target))}
}}
'''


def stage(folder: Path, name: str, *prims: str) -> Path:
    path = folder / name
    path.write_text('#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n\n' + "\n".join(prims))
    return path


def render(path: Path, width: int, height: int) -> np.ndarray:
    renderer = Renderer(load_usd(path), RenderSettings(width=width, height=height), frames=[1.0])
    try:
        return renderer.frame(1.0)[..., :3]
    finally:
        renderer.release()


def highlights(folder: Path) -> None:
    prims = [look("Floor_look", (0.08, 0.08, 0.09), (0.0, 0.0, 0.0), 0.9), floor("Floor_look")]
    for k, roughness in enumerate((0.1, 0.2, 0.35, 0.5)):
        prims += [look(f"Glossy{k}", (0.05, 0.07, 0.12), (0.6, 0.6, 0.6), roughness),
                  sphere(f"Ball{k}", (-2.4 + 1.6 * k, 0.6, 0.0), 0.6, f"Glossy{k}")]
    prims += [rect("Panel", (0.0, 2.0, 2.6), (0.0, 0.6, 0.0), 2.4, 0.6, 20.0),
              camera((0.0, 1.2, 6.5), (0.0, 0.55, 0.0), 640 / 240, 14.0)]
    write_png(IMAGES / "area-highlights.png", to_display(render(stage(folder, "highlights.usda", *prims), 640, 240)))


def shader_ball() -> float:
    """Writes the picture; the relative RMSE of the beauty against the reference."""
    path = ROOT / "scenes" / "shader_ball.usda"
    ours = render(path, BALL_SIZE, BALL_SIZE)
    ref = reference(load_usd(path), 1.0, BALL_SIZE, BALL_SIZE, area_samples=256).beauty[..., :3]
    gap = np.full((BALL_SIZE, 6, 3), 255, dtype=np.uint8)
    write_png(IMAGES / "shader-ball.png", np.concatenate([to_display(ours), gap, to_display(ref)], axis=1))
    return relative_rmse(ours, ref)


def light_linking(folder: Path) -> None:
    prims = [look("Floor_look", (0.4, 0.4, 0.4), (0.0, 0.0, 0.0), 0.9), floor("Floor_look"),
             look("White", (0.7, 0.7, 0.7), (0.2, 0.2, 0.2), 0.4)]
    for name, x in (("Left", -1.5), ("Middle", 0.0), ("Right", 1.5)):
        prims.append(sphere(name, (x, 0.6, 0.0), 0.6, "White"))
    prims += [rect("Key", (0.0, 3.0, 2.0), (0.0, 0.6, 0.0), 1.5, 1.5, 4.0),
              rect("Red", (-2.5, 1.5, 1.5), (0.0, 0.6, 0.0), 1.0, 1.0, 12.0, (1.0, 0.15, 0.1),
                   "uniform bool collection:lightLink:includeRoot = 0\n    rel collection:lightLink:includes = </Middle>",
                   '"CollectionAPI:lightLink"'),
              rect("Blue", (2.5, 1.5, 1.5), (0.0, 0.6, 0.0), 1.0, 1.0, 12.0, (0.1, 0.3, 1.0),
                   "rel collection:lightLink:excludes = </Middle>", '"CollectionAPI:lightLink"'),
              camera((0.0, 1.6, 6.0), (0.0, 0.5, 0.0), 2.0, 14.0)]
    write_png(IMAGES / "light-linking.png", to_display(render(stage(folder, "linking.usda", *prims), 512, 256)))


def emitting(body: str, intensity: float, color) -> str:
    """A gprim's text made a MeshLightAPI emitter."""
    head, rest = body.split("(prepend apiSchemas = [\"MaterialBindingAPI\"])", 1)
    return (head + '(prepend apiSchemas = ["MaterialBindingAPI", "MeshLightAPI"])'
            + rest.replace("{", f"{{\n    float inputs:intensity = {intensity}\n    color3f inputs:color = {tuple(color)}\n"
                                  '    uniform token luces:shadow:filter = "pcss"', 1))


def mesh_lights(folder: Path) -> None:
    card = '''def Mesh "Card" (prepend apiSchemas = ["MaterialBindingAPI"])
{
    point3f[] points = [(1.2, 0.1, -0.6), (1.2, 0.1, 0.6), (1.2, 1.3, 0.6), (1.2, 1.3, -0.6)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Dark>
}
'''
    box = '''def Cube "Box" (prepend apiSchemas = ["MaterialBindingAPI"])
{
    double size = 0.6
    double3 xformOp:translate = (0.3, 0.3, 0.2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Grey>
}
'''
    prims = [look("Floor_look", (0.45, 0.45, 0.45), (0.0, 0.0, 0.0), 0.9), floor("Floor_look"),
             look("Grey", (0.5, 0.5, 0.5), (0.1, 0.1, 0.1), 0.5), look("Dark", (0.05, 0.05, 0.05), (0.0, 0.0, 0.0), 0.9),
             box, emitting(card, 3.0, (0.4, 0.7, 1.0)),
             emitting(sphere("Glow", (-0.9, 0.45, -0.1), 0.3, "Dark"), 6.0, (1.0, 0.55, 0.2)),
             camera((0.4, 2.2, 4.5), (0.0, 0.4, 0.0), 2.0, 14.0)]
    write_png(IMAGES / "mesh-lights.png", to_display(render(stage(folder, "mesh_lights.usda", *prims), 512, 256)))


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        highlights(Path(tmp))
        light_linking(Path(tmp))
        mesh_lights(Path(tmp))
    error = shader_ball()
    body = "\n".join([
        "Made by `python docs/make_area_light_images.py`.", "",
        "![Spheres of roughness 0.1, 0.2, 0.35 and 0.5 under one 2.4 x 0.6 m RectLight]"
        "(images/area-highlights.png)", "",
        "Rect-light highlights: the smooth spheres mirror the light's rectangle, rougher ones blur it. "
        "The lobe is the unnormalized (N·H)^n of the Blinn-Phong model, whose integral 2π/(n+1) falls "
        "as n grows, so under an area light a sharper highlight is also a dimmer one (a point light's "
        "peak is k_s·I whatever n).", "",
        "![scenes/shader_ball.usda: Luces (left) and the area-sampled reference (right)](images/shader-ball.png)", "",
        f"The shader ball at {BALL_SIZE}x{BALL_SIZE}, Luces (left) against the ray-cast reference "
        f"(256 strata per pixel and light, right): relative RMSE of the beauty {100 * error:.1f} %, most of "
        "it the wide-lobe specular of the rough floor and backdrop (see *Shadows of area lights*).", "",
        "![Light linking: a red light linked to the middle sphere only, a blue one excluding it]"
        "(images/light-linking.png)", "",
        "Light linking (`collection:lightLink`): a white RectLight lights all three spheres, a red one "
        "only the middle sphere (`includeRoot = 0`, `includes = </Middle>`), a blue one all but it "
        "(`excludes = </Middle>`).", "",
        "![MeshLightAPI: a glowing sphere and a glowing card beside a grey box](images/mesh-lights.png)", "",
        "MeshLightAPI geometry (*Mesh lights* above): the sphere's 2048 facets merge into 8 rect "
        "emitters, the card is one; both are drawn with their radiance, light the floor and the box, "
        "and cast PCSS shadows (of the box; neither shadows itself)."])
    write_section(ROOT / "docs" / "radiometry.md", "area-light-images", body, must_exist=True)
    print(body)


if __name__ == "__main__":
    main()
