"""The package version: pyproject.toml reads it from here, and every EXR records it (``luces:version``)."""

__version__ = "0.1.0"
