"""Stress cases about long runs: sequence_orbit's light circles a cube every 20 frames, so every
frame re-renders the six cube-map tiles and frame t + 20 must equal frame t bit for bit.

Memory is watched three ways while ``render_sequence`` writes real EXRs: Python allocations
(tracemalloc, current size), the process's resident set (/proc/self/statm), and the live
moderngl objects (the renderer's buffers, vertex arrays, textures, framebuffers, programs; counted
through the garbage collector, as moderngl keeps no count). Each must be flat once the first orbit
is done. The fast run takes 60 frames; the full 1000 are ``-m heavy``.
"""
from __future__ import annotations

import gc
import hashlib
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import renderer
from helpers import exr_bytes, gl_object_count, load_case, record, rss_mib
from make_stress import ORBIT_PERIOD, SEQUENCE_FRAMES
from renderer.frame_loop import RenderSettings, render_sequence

SIZE = 32
COUNT_EVERY = 10  # frames between GL object counts (a full garbage-collector walk)


class Watch:
    """Measurements taken in render_sequence's on_frame callback, in storage allocated up front
    so that the watching itself does not grow the traced memory: RSS every frame; after a
    garbage collection every COUNT_EVERY frames, traced Python memory and live GL objects; and
    whether each frame's pixels equal those one orbit earlier (a ring of digests)."""

    def __init__(self, count: int) -> None:
        self.frame = 0
        self.rss = np.zeros(count)  # MiB
        self.python = np.zeros(count // COUNT_EVERY, dtype=np.int64)  # bytes, at checkpoints
        self.gl_objects = np.zeros(count // COUNT_EVERY, dtype=np.int64)
        self.ring = [b""] * ORBIT_PERIOD
        self.drifting = 0

    def __call__(self, t: float, pixels: np.ndarray) -> None:
        digest = hashlib.sha256(np.ascontiguousarray(pixels).tobytes()).digest()
        slot = self.frame % ORBIT_PERIOD
        self.drifting += self.frame >= ORBIT_PERIOD and digest != self.ring[slot]
        self.ring[slot] = digest
        self.rss[self.frame] = rss_mib()
        self.frame += 1
        if self.frame % COUNT_EVERY == 0:
            gc.collect()
            self.python[self.frame // COUNT_EVERY - 1] = tracemalloc.get_traced_memory()[0]
            self.gl_objects[self.frame // COUNT_EVERY - 1] = gl_object_count()


def watch_sequence(count: int, folder: Path, ctx) -> tuple[Watch, object]:
    scene = load_case("sequence_orbit")
    watch = Watch(count)
    tracemalloc.start()
    try:
        result = render_sequence(scene, [float(t) for t in range(1, count + 1)], str(folder / "orbit.####.exr"),
                                 RenderSettings(width=SIZE, height=SIZE, aovs=("shadow",)), show_progress=False,
                                 ctx=ctx, on_frame=watch)
    finally:
        tracemalloc.stop()
    return watch, result


def check_flat(watch: Watch, result, count: int, rss_limit_mib: float, python_limit: int, record_property) -> None:
    """After the first orbit: RSS grows < rss_limit_mib, traced Python memory < python_limit bytes,
    the GL object count not at all; frame t + 20 = frame t; six shadow tiles every frame."""
    settled = ORBIT_PERIOD // COUNT_EVERY - 1  # the checkpoint at the end of the first orbit
    rss_growth = float(np.max(watch.rss[ORBIT_PERIOD:]) - watch.rss[ORBIT_PERIOD - 1])
    python_growth = int(np.max(watch.python[settled:]) - watch.python[settled])
    counts = watch.gl_objects[settled:]
    record(record_property, case="sequence_orbit", frames=count, rss_growth_mib=rss_growth,
           python_growth_bytes=python_growth, gl_objects_min=int(counts.min()), gl_objects_max=int(counts.max()),
           drifting_frames=watch.drifting, ms_per_frame_median=float(np.median(result.ms_per_frame)))
    assert len(result.files) == count and all(f.exists() for f in result.files)
    assert result.counters.shadow_passes == 6 * count and result.counters.shadow_reuses == 0
    assert rss_growth < rss_limit_mib, f"RSS grew {rss_growth:.1f} MiB after frame {ORBIT_PERIOD}"
    assert python_growth < python_limit, f"Python memory grew {python_growth} bytes after frame {ORBIT_PERIOD}"
    assert counts.min() == counts.max(), watch.gl_objects
    assert watch.drifting == 0, f"{watch.drifting} frames differ from the frame one orbit earlier"


def test_60_frames_stay_flat(gl_ctx, tmp_path, record_property):
    """60 frames: RSS grows < 4 MiB and Python memory < 64 KiB after frame 20 (one frame's pixels
    and AOVs are 20 KiB, so keeping frames would show), GL objects constant, no drift."""
    watch, result = watch_sequence(60, tmp_path, gl_ctx)
    check_flat(watch, result, 60, 4.0, 64 << 10, record_property)


@pytest.mark.heavy
def test_1000_frames_stay_flat(gl_ctx, tmp_path, record_property):
    """1000 frames: RSS grows < 8 MiB and Python memory < 256 KiB after frame 20 (the result's
    list of written paths and timings is ~110 bytes a frame), GL objects constant, frame t + 20
    bit-identical to frame t all the way."""
    watch, result = watch_sequence(SEQUENCE_FRAMES, tmp_path, gl_ctx)
    check_flat(watch, result, SEQUENCE_FRAMES, 8.0, 256 << 10, record_property)


CALLS = 6


def test_repeated_render_calls_do_not_leak(tmp_path, record_property):
    """renderer.render called again and again (each with its own context, as a script would) keeps
    the RSS within 1 MiB per call after the first call."""
    scene = load_case("sequence_orbit")
    rss = []
    for i in range(CALLS):
        renderer.render(scene, [1.0], str(tmp_path / f"call{i}.####.exr"), width=SIZE, height=SIZE)
        rss.append(rss_mib())
    per_call = (rss[-1] - rss[0]) / (CALLS - 1)
    record(record_property, case="sequence_orbit", rss_growth_per_call_mib=per_call)
    assert per_call < 1.0, f"RSS grows {per_call:.1f} MiB per renderer.render call"


def test_exr_bytes_do_not_depend_on_the_clock(gl_ctx, tmp_path, record_property):
    """The same frame written twice, the second time a clock second later: identical files."""
    scene = load_case("sequence_orbit")
    settings = RenderSettings(width=SIZE, height=SIZE)
    first = render_sequence(scene, [1.0], str(tmp_path / "a.####.exr"), settings, show_progress=False, ctx=gl_ctx)
    time.sleep(1.05)
    second = render_sequence(scene, [1.0], str(tmp_path / "b.####.exr"), settings, show_progress=False, ctx=gl_ctx)
    a, b = first.files[0].read_bytes(), second.files[0].read_bytes()
    differing = sum(x != y for x, y in zip(a, b)) + abs(len(a) - len(b))
    record(record_property, case="sequence_orbit", differing_bytes=differing,
           identical_without_datetime=exr_bytes(first.files[0]) == exr_bytes(second.files[0]))
    assert a == b, f"{differing} bytes differ"
