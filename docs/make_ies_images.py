"""docs/images/ies_profiles.png: IES profiles on a floor, seen from above (docs/ies.md).

A point-like sphere light 1.5 m above a grey floor, aimed straight down, its +X to the right of
the picture and its +Y up it. Left: a hand-made profile bright only between horizontal angles 0
and 90 (from +X towards +Y), so the top-right quadrant is lit. Middle: the same profile with
``angleScale`` 0.5, which narrows it to half the vertical angles. Right: a rotationally symmetric
downlight with ``normalize`` on. The profiles are written here, into a temporary folder.

    python docs/make_ies_images.py
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.tools.tonemap import to_display, write_png

OUT = Path(__file__).parent / "images" / "ies_profiles.png"
SIZE = 256


def lm63(vertical, horizontal, candela) -> str:
    """An IESNA LM-63-2002 type C file of ``candela`` (one row per horizontal angle)."""
    lines = ["IESNA:LM-63-2002", "[TEST] docs/make_ies_images.py", "TILT=NONE",
             f"1 -1 1 {len(vertical)} {len(horizontal)} 1 2 0 0 0", "1 1 50",
             " ".join(f"{v:g}" for v in vertical), " ".join(f"{h:g}" for h in horizontal)]
    return "\n".join(lines + [" ".join(f"{c:.6g}" for c in row) for row in candela]) + "\n"


def profiles(folder: Path) -> None:
    v = np.arange(0.0, 91.0, 5.0)
    quadrant = [np.where((h > 0) & (h < 90), 10.0 * np.cos(np.radians(v)) ** 0.5, 0.0) for h in (0, 10, 80, 90, 360)]
    (folder / "quadrant.ies").write_text(lm63(v, [0, 10, 80, 90, 360], quadrant))
    (folder / "downlight.ies").write_text(lm63(v, [0], [np.exp(-(v / 25.0) ** 2)]))


def stage(profile: str, *extra: str) -> str:
    lines = "\n        ".join((f"asset inputs:shaping:ies:file = @{profile}@",) + extra)
    return f'''#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)

def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]
    normal3f[] normals = [(0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0)] (interpolation = "vertex")
    rel material:binding = </Grey>
}}

def Material "Grey"
{{
    token outputs:surface.connect = </Grey/Surface.outputs:surface>
    def Shader "Surface"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (0.6, 0.6, 0.6)
        float inputs:roughness = 1
        token outputs:surface
    }}
}}

def SphereLight "Light" (prepend apiSchemas = ["ShapingAPI"])
{{
    matrix4d xformOp:transform = ((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 1.5, 0, 1))
    uniform token[] xformOpOrder = ["xformOp:transform"]
    float inputs:intensity = 4
    float inputs:radius = 0.02
    bool inputs:normalize = 1
    bool treatAsPoint = 1
    {lines}
}}

def Camera "Top"
{{
    matrix4d xformOp:transform = ((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 6, 0, 1))
    uniform token[] xformOpOrder = ["xformOp:transform"]
    float focalLength = 20
    float horizontalAperture = 24
    float verticalAperture = 24
    float2 clippingRange = (0.1, 100)
}}
'''


def main() -> None:
    panels = []
    with tempfile.TemporaryDirectory() as folder:
        profiles(Path(folder))
        for name, text in (("plain", stage("quadrant.ies")),
                           ("scaled", stage("quadrant.ies", "float inputs:shaping:ies:angleScale = 0.5")),
                           ("downlight", stage("downlight.ies", "bool inputs:shaping:ies:normalize = 1"))):
            path = Path(folder) / f"{name}.usda"
            path.write_text(text)
            scene = load_usd(path)
            for warning in scene.warnings:
                print("warning:", warning)
            renderer = Renderer(scene, RenderSettings(width=SIZE, height=SIZE, half=False, supersample=2))
            panels.append(to_display(renderer.frame(scene.start)[..., :3]))
    gap = np.full((SIZE, 4, 3), 255, np.uint8)
    write_png(OUT, np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
