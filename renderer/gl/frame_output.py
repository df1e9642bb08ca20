"""Frame output: the main pass's pixels read back into the EXR's channels, their names, and the
metadata and settings each EXR carries."""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..version import __version__
from ..plan import Plan
from ..scene import Camera, Scene
from ..scene.camera import projection_matrix, view_matrix
from ..scene.frame import camera_state
from .main_pass import MainPass

if TYPE_CHECKING:
    from ..frame_loop import RenderSettings

HALF_MAX = 65504.0
_HALF_NONFINITE = 0x7C00  # |bits| of a half float at or above this: inf or NaN


def overflows_half(pixels: np.ndarray) -> bool:
    """Whether a frame holds finite values that half floats would turn into inf."""
    if pixels.max(initial=0.0) <= HALF_MAX and pixels.min(initial=0.0) >= -HALF_MAX:
        return False  # the usual frame, in two reductions; NaN or inf fail both tests and go on
    finite = pixels[np.isfinite(pixels)]
    return bool(finite.size and np.abs(finite).max() > HALF_MAX)


def scene_hash(scene: Scene) -> str:
    """luces:sceneHash: the scene file's bytes and those of the jobs that changed it (so --resume
    redoes frames after a job's edit). Sublayers, references, textures and shaders are not in it."""
    files = [p for p in (Path(n) for n in (*scene.job_files, scene.source)) if p.is_file()]
    if not files:
        return ""
    digest = hashlib.sha256()
    for p in files:
        digest.update(p.read_bytes())
    return digest.hexdigest()[:16]


class FrameOutput:
    """Reads ``main_pass``'s colour targets as the output channels and describes the frame."""

    def __init__(self, main_pass: MainPass, plan: Plan, scene: Scene, camera: Camera, settings: RenderSettings,
                 gl_renderer: str) -> None:
        self.main_pass, self.plan, self.scene, self.camera = main_pass, plan, scene, camera
        self.settings, self.gl_renderer = settings, gl_renderer

    def read_back(self, half: bool = False) -> np.ndarray:
        """Float32 pixels of the main pass (RGBA, then AOV channels), top row first.

        With ``half`` the GL converts to float16 as it reads (round to nearest even, as OpenEXR
        would): half the bytes to move, and no conversion left for the EXR writer, which shares the
        CPU with the rasterizer. Where a value does not fit in half (or is not finite) float32
        comes back instead, so that the caller can still write that frame as float. Supersampled
        frames are averaged in float, so they come back as float32 too.
        """
        k = self.settings.supersample
        if half and k == 1:
            pixels = self._read_layers("f2", np.float16)
            if int((pixels.view(np.uint16) & 0x7FFF).max(initial=0)) < _HALF_NONFINITE:
                return pixels
        pixels = self._read_layers("f4", np.float32)
        if k > 1:  # box filter of the k x k samples of each pixel
            h, w = pixels.shape[:2]
            pixels = pixels.reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
        return np.ascontiguousarray(pixels)

    def _read_layers(self, gl_dtype: str, dtype: type) -> np.ndarray:
        """Every colour target read as ``gl_dtype``, assembled into the output channels, top row first."""
        k = self.settings.supersample
        w, h = self.settings.width * k, self.settings.height * k
        fbo, variant = self.main_pass.output_fbo, self.plan.variant

        def layer(i: int) -> np.ndarray:
            return np.frombuffer(fbo.read(components=4, dtype=gl_dtype, attachment=i), dtype=dtype).reshape(h, w, 4)

        parts = [layer(0)]
        if variant.shadow_aov_targets:
            shadows = [layer(1 + i) for i in range(variant.shadow_aov_targets)]
            parts.append(np.concatenate(shadows, axis=2)[:, :, :len(self.plan.shadowed)])
        if variant.geometry_aov and {"N", "Z"} & set(self.settings.aovs):  # MSAA has it for its resolve alone
            geometry = layer(variant.color_targets - 1)
            if "N" in self.settings.aovs:
                parts.append(geometry[:, :, :3])
            if "Z" in self.settings.aovs:
                parts.append(geometry[:, :, 3:4])
        return np.ascontiguousarray((np.concatenate(parts, axis=2) if len(parts) > 1 else parts[0])[::-1])

    def channel_names(self) -> list[str]:
        names = ["R", "G", "B", "A"]
        variant = self.plan.variant
        if variant.shadow_aov_targets:
            names += [f"shadow.{s.path.strip('/').replace('/', '_')}" for s in self.plan.shadowed]
        if variant.geometry_aov and "N" in self.settings.aovs:
            names += ["N.X", "N.Y", "N.Z"]
        if variant.geometry_aov and "Z" in self.settings.aovs:
            names += ["Z"]
        return names

    def metadata(self, t: float, counters: dict[str, Any], extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """The EXR metadata of frame ``t``; ``counters`` goes into ``luces:counters``."""
        cam = camera_state(self.camera, t)
        w, h = self.settings.width, self.settings.height
        view = view_matrix(cam)
        return {
            "worldToCamera": view,
            "worldToNDC": projection_matrix(cam, w / h) @ view,
            "luces:frame": float(t),
            "luces:scene": self.scene.source,
            "luces:sceneHash": scene_hash(self.scene),
            "luces:settings": self.settings_json(),
            "luces:version": __version__,
            "luces:glRenderer": self.gl_renderer,
            "luces:depth": self.main_pass.depth.description,
            "luces:counters": json.dumps(counters, sort_keys=True),
            # the camera's exposure with --exposure, in stops, and the factor the beauty got
            "luces:exposure": math.log2(cam.exposure_scale(self.settings.exposure)),
            "luces:exposureScale": cam.exposure_scale(self.settings.exposure),
            **(extra or {}),
        }

    def settings_json(self) -> str:
        """The settings as the EXR metadata ``luces:settings`` holds them."""
        return json.dumps(asdict(self.settings), sort_keys=True)
