"""The layers of DESIGN.md hold at import time: the plan decides without GL, and the real-time
path leaves the optional reference extra alone. Each import runs in a fresh interpreter, so what
another test imported does not count."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def modules_after(statement: str) -> list[str]:
    """The modules loaded in a fresh Python after running ``statement``."""
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def test_the_plan_imports_no_gl():
    loaded = modules_after("import renderer.plan")
    assert "moderngl" not in loaded
    assert not [m for m in loaded if m == "renderer.gl" or m.startswith("renderer.gl.")]


@pytest.mark.parametrize("module", ["renderer.frame_loop", "renderer.gl.main_pass", "renderer.gl.shadow_pass"])
def test_the_real_time_path_imports_no_reference(module):
    loaded = modules_after(f"import {module}")
    assert not [m for m in loaded if m == "renderer.reference" or m.startswith("renderer.reference.")]
    assert "embreex" not in loaded


def test_the_plans_light_block_size_is_the_packers():
    """plan.py states the block's size from the limits; the packer's declaration must agree."""
    from renderer.gl import light_block
    from renderer.plan import LIGHT_BLOCK_BYTES

    assert LIGHT_BLOCK_BYTES == light_block.block_size()


def test_the_frame_loop_does_not_import_the_package_face():
    """renderer/__init__.py is the public face over the frame loop, not a module the loop reads:
    every ``from . import x`` there names a submodule, and nothing imports ``renderer`` itself."""
    tree = ast.parse((ROOT / "renderer" / "frame_loop.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert all(alias.name.split(".")[0] != "renderer" for alias in node.names), ast.unparse(node)
        elif isinstance(node, ast.ImportFrom) and node.level == 1 and node.module is None:
            for alias in node.names:
                package = ROOT / "renderer"
                assert (package / f"{alias.name}.py").is_file() or (package / alias.name).is_dir(), ast.unparse(node)
