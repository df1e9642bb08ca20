"""Build hook: ship the top-level shaders/ and schemas/ folders inside the wheel.

The source tree keeps GLSL and JSON Schema at the top level (where people look for them);
an installed wheel finds the same files under ``renderer/_data/`` (see renderer/resources.py).
"""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).parent


class BuildWithData(build_py):
    def run(self) -> None:
        super().run()
        target = Path(self.build_lib) / "renderer" / "_data"
        for folder in ("shaders", "schemas"):
            if not (HERE / folder).is_dir():
                continue
            dst = target / folder
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(HERE / folder, dst)


setup(cmdclass={"build_py": BuildWithData})
