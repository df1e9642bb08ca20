"""Drive a scene's lights from a script and write the EXR sequence.

The courtyard's lamp dims over the frames (an override over its animation, set each frame), the
left spot's shadow goes off halfway, and a scripted light that casts is added from the first
frame. Nothing recompiles: the registry changes what each frame draws.

    python examples/drive_lights.py --output out/drive.####.exr [--width 320 --height 180 --frames 24]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import renderer
from renderer.frame_loop import Renderer, RenderSettings
from renderer.frames import output_paths
from renderer.io.exr import BackgroundWriter
from renderer.scene import SPHERE, Light, Track

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "courtyard_small.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="out/drive.####.exr", help="EXR pattern, #### for the frame")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=180)
    parser.add_argument("--frames", type=int, default=24)
    args = parser.parse_args()

    scene = renderer.load(SCENE)
    frames = [float(f) for f in range(1, args.frames + 1)]
    r = Renderer(scene, RenderSettings(args.width, args.height), frames=frames, script_shadows=True)
    ids = dict(zip((light.path for light in scene.lights), r.scene_light_ids))
    lamp, spot = ids["/World/Lights/lamp"], ids["/World/Lights/spot_left"]
    beacon = r.registry.create_light(Light("/Script/Beacon", SPHERE, Track.constant(_translate((1.5, 2.5, 1.5))),
                                           intensity=Track.constant(40.0), radius=Track.constant(0.05)))
    r.registry.create_shadow(beacon, resolution=512, filter="pcf", kernel=2)

    paths = output_paths(args.output, frames)
    paths[0].parent.mkdir(parents=True, exist_ok=True)
    writer = BackgroundWriter()
    try:
        for i, (t, path) in enumerate(zip(frames, paths)):
            r.registry.update_light(lamp, intensity=80.0 * (1.0 - i / len(frames)))  # dims to nothing
            if i == len(frames) // 2:
                r.registry.disable_shadow(spot)
            pixels = r.frame(t)
            writer.submit(path, pixels, r.channel_names(), r.metadata(t))
        writer.close()
    finally:
        r.release()
    print(f"wrote {len(paths)} frames to {paths[0].parent}/")


def _translate(position: tuple[float, float, float]) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = position
    return m


if __name__ == "__main__":
    main()
