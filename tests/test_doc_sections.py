"""The generated parts of the docs: each script rewrites only its own marked section."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.doc_sections import sections, write_section  # noqa: E402


def test_sections_with_hyphenated_names_survive_a_rewrite_of_another(tmp_path):
    """render_bench.py keeps every other script's section when it rewrites BENCHMARKS.md: a name
    with a hyphen (shader-costs) is a section like any other."""
    doc = tmp_path / "DOC.md"
    write_section(doc, "plan", "plan body", new_file="# Doc\n")
    write_section(doc, "shader-costs", "costs body")
    write_section(doc, "plan", "plan body, rerun")
    found = sections(doc.read_text())
    assert list(found) == ["plan", "shader-costs"]
    assert "plan body, rerun" in found["plan"] and "costs body" in found["shader-costs"]
    assert doc.read_text().startswith("# Doc\n")
