"""Renders the pictures in the docs (run: python docs/make_images.py).

docs/images/courtyard-frame1.png   demo frame 1 at 1280x720, all four lights shadowed (defaults)
docs/images/courtyard-noshadow.png the same frame with shadow:enable forced off
docs/images/pcss-closeup.png       a close-up of the demo with PCSS soft shadows
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import renderer  # noqa: E402
from renderer.frame_loop import Renderer, RenderSettings  # noqa: E402
from renderer.scene import Camera, Track  # noqa: E402
from renderer.scene.camera import look_at  # noqa: E402
from renderer.tools.tonemap import to_display, write_png  # noqa: E402

OUT = ROOT / "docs" / "images"
SCENE = ROOT / "scenes" / "courtyard.usda"


def save(name: str, scene, settings: RenderSettings, t: float = 1.0) -> None:
    r = Renderer(scene, settings, frames=[t])
    pixels = r.frame(t)
    r.release()
    write_png(OUT / name, to_display(pixels[:, :, :3], curve="filmic"))
    print("wrote", OUT / name)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    save("courtyard-frame1.png", renderer.load(SCENE), RenderSettings(1280, 720))
    plain = renderer.load(SCENE)
    for light in plain.lights:
        light.shadow = replace(light.shadow, enable=Track.constant(False))
    save("courtyard-noshadow.png", plain, RenderSettings(1280, 720))
    close = renderer.load(SCENE)
    cam = close.cameras[0]
    close.cameras.insert(0, Camera("/closeup", Track.constant(look_at((1.5, 2.0, 5.5), (0.0, 0.4, 3.0))),
                                   focal_length=Track.constant(35.0), horizontal_aperture=cam.horizontal_aperture,
                                   vertical_aperture=cam.vertical_aperture, near=0.05, far=100.0))
    for light in close.lights:
        light.shadow = replace(light.shadow, filter="pcss")
    save("pcss-closeup.png", close, RenderSettings(960, 540, camera="/closeup"))


if __name__ == "__main__":
    main()
