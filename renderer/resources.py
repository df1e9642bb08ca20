"""Where shaders and schemas live, both in a source checkout and in an installed wheel."""
from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _find(folder: str) -> Path:
    for candidate in (_PACKAGE.parent / folder, _PACKAGE / "_data" / folder):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"Luces data folder '{folder}' not found next to the package ({_PACKAGE}); reinstall luces"
    )


def shaders_dir() -> Path:
    """Folder holding ``*.vert``/``*.frag`` and ``include/*.glsl``."""
    return _find("shaders")


def schemas_dir() -> Path:
    """Folder holding the JSON Schemas of scenes and jobs."""
    return _find("schemas")
