"""Scenes, robots and parts as data (TOML). Nothing to import but their folder."""

from pathlib import Path

SCENES_DIR = Path(__file__).resolve().parent
"""The folder holding the scene files, with ``robots/`` and ``parts/`` below it."""

__all__ = ["SCENES_DIR"]
