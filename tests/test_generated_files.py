"""Every committed generated file is what its generator writes now, compared by content.

The generators run here, into a temporary folder; each output is compared with the committed
file: text structure exact and numbers within 1e-9 relative (USD files), pixels within half
float's rounding (environment maps). Byte equality would fail on a machine whose CPU or numpy
build rounds a float's last digit differently.
"""
from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from content import content_difference
from renderer.lighting import envmap

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


def _generator(name: str, folder: Path = SCENES):
    sys.path.insert(0, str(folder))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(folder))


def _write_usd_scenes(out: Path) -> list[Path]:
    written = []
    for module, names in (("make_courtyard", ["courtyard.usda"]), ("make_many_lights", ["many_lights.usda"]),
                          ("make_shader_ball", ["shader_ball.usda"])):
        for name in names:
            _generator(module).build(out / name)
            written.append(out / name)
    for name, build in _generator("make_shadow_scenes").SCENES.items():
        build(out / name)
        written.append(out / name)
    return written


def test_generator_outputs_match_by_content_not_bytes():
    """The comparison itself: a last-digit rounding difference passes, any other change fails."""
    assert content_difference("x = 0.7725116138598741", "x = 0.772511613859874") is None
    assert content_difference("x = 0.77251", "x = 0.77252") is not None
    assert content_difference("float intensity = 1", "float exposure = 1") is not None
    assert content_difference("(1, 2)", "(1, 2, 3)") is not None


def test_committed_usd_scenes_are_the_generators_output(tmp_path):
    written = _write_usd_scenes(tmp_path)
    assert len(written) >= 5
    for path in written:
        committed = SCENES / path.name
        problem = content_difference(committed.read_text(), path.read_text())
        assert problem is None, f"{committed.name} is stale ({problem}): run its scenes/make_*.py"


def test_committed_maps_are_what_the_generator_writes(tmp_path):
    subprocess.run([sys.executable, str(SCENES / "make_envmaps.py"), "--out", str(tmp_path)],
                   check=True, capture_output=True)
    for name in ("sky.exr", "sun_sky.exr", "studio.exr"):
        committed = envmap.read_latlong(SCENES / "env" / name)
        fresh = envmap.read_latlong(tmp_path / name)
        assert committed.shape == fresh.shape == (128, 256, 3)
        # one half-float step (2^-10 relative) allows a last-bit difference in the generator's math
        np.testing.assert_allclose(fresh, committed, rtol=2.0 ** -10, atol=1e-7, err_msg=name)
    sun = envmap.read_latlong(SCENES / "env" / "sun_sky.exr")
    assert sun.max() == pytest.approx(1e4, rel=1e-3) and sun.max() / np.median(sun) > 1e4


def test_reliability_limits_table_is_current():
    """docs/reliability.md's limits table is what docs/make_reliability.py writes from renderer/limits.py."""
    run = subprocess.run([sys.executable, str(ROOT / "docs" / "make_reliability.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_architecture_module_table_is_current():
    """docs/architecture.md lists every module of renderer/ with its docstring's first line."""
    run = subprocess.run([sys.executable, str(ROOT / "docs" / "make_architecture.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_shader_docs_tables_are_current():
    """docs/shaders.md's hook, input and uniform-type tables are what docs/make_shader_docs.py
    writes from the contract files, the block declarations and the uniform type tables."""
    run = subprocess.run([sys.executable, str(ROOT / "docs" / "make_shader_docs.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_the_gobo_example_is_what_its_generator_writes(tmp_path):
    """examples/shaders/gobo.usda (with the spot's projection matrix) and slide.png."""
    _generator("make_gobo", ROOT / "examples" / "shaders").build(tmp_path)
    committed = ROOT / "examples" / "shaders"
    problem = content_difference((committed / "gobo.usda").read_text(), (tmp_path / "gobo.usda").read_text())
    assert problem is None, f"gobo.usda is stale ({problem}): run examples/shaders/make_gobo.py"
    from renderer.gl.textures import read_rgba
    np.testing.assert_array_equal(read_rgba(committed / "slide.png", "u_gobo"), read_rgba(tmp_path / "slide.png", "u_gobo"))
