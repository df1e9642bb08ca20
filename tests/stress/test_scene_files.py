"""The committed stress scenes are exactly what scenes/stress/make_stress.py writes, small, and each
states its expectation (the layer doc the stress table quotes)."""
from __future__ import annotations

from content import content_difference
from helpers import SCENES, expectation
from make_stress import CASES, write_all

MAX_BYTES = 50 * 1024


def test_committed_scenes_are_the_generators_output(tmp_path, record_property):
    """Every committed .usda is what the generator writes (by content: structure exact, numbers within
    1e-9 relative, since another machine may print a float's last digit differently), and under 50 KB."""
    written = write_all(tmp_path)
    record_property("case", "all")
    record_property("largest_kib", max(p.stat().st_size for p in written) / 1024)
    assert sorted(p.name for p in SCENES.glob("*.usda")) == sorted(p.name for p in written)
    for path in written:
        committed = SCENES / path.name
        problem = content_difference(committed.read_text(), path.read_text())
        assert problem is None, f"{committed.name} is stale ({problem}): run scenes/stress/make_stress.py"
        assert committed.stat().st_size < MAX_BYTES


def test_every_case_states_its_expectation():
    """Each scene's layer doc is its generator's stated expectation."""
    for name, case in CASES.items():
        assert expectation(name) == case.doc and len(case.doc) > 40
