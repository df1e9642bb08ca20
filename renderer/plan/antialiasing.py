"""Antialiasing as the plan sees it: supersampling (k x k shaded samples per pixel) and MSAA (N
coverage samples per pixel, each taking the shade of a pixel nearby; renderer/gl/msaa.py), and the main pass's target memory.
Pure: no GL (docs/antialiasing.md)."""
from __future__ import annotations

from typing import Any

MSAA_COUNTS = (1, 4, 8)  # samples per pixel; 1 is off
MSAA_FILTERS = ("box", "blackman-harris")


def target_bytes(width: int, height: int, color_targets: int, supersample: int = 1, msaa: int = 1) -> int:
    """GPU memory of the main pass's targets: RGBA32F colour and 32-bit depth per shaded sample
    (k^2 a pixel) and, with MSAA, per coverage sample (k^2 N) an R32F key and a depth, and the
    single-sample colour targets the resolve writes (an upper bound where the GL takes two coverage
    passes of N/2: their depth buffer is shared)."""
    pixels = width * height * supersample * supersample
    coverage = msaa * (4 + 4) + 16 * color_targets if msaa > 1 else 0
    return pixels * (16 * color_targets + 4 + coverage)


def antialiasing_report(supersample: int, msaa: int, msaa_filter: str, framebuffer_bytes: int) -> dict[str, Any]:
    """What ``luces inspect`` says of the antialiasing: the sample counts, shaded and covered, and the memory."""
    return {"supersample": supersample, "msaa": msaa, "msaa_filter": msaa_filter if msaa > 1 else None,
            "shaded_samples_per_pixel": supersample * supersample,
            "coverage_samples_per_pixel": supersample * supersample * msaa,
            "target_bytes": framebuffer_bytes}
