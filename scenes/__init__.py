"""Scenes, robots, parts and drives as data (TOML): their folder, and a scene's text
ready to be copied elsewhere."""

import re
from pathlib import Path

SCENES_DIR = Path(__file__).resolve().parent
"""The folder holding the scene files, with ``robots/``, ``parts/`` and ``drives/`` below
it."""

__all__ = ["SCENES_DIR", "movable_text"]

_FILE_KEYS = re.compile(
    r'^(\s*(?:robot|file|drawing|q7_drive|calibration)\s*=\s*")([^"/][^"]*)"', re.M
)


def movable_text(scene: Path | str) -> str:
    """The text of a scene file whose files (``robot``, ``file``, ``drawing``,
    ``q7_drive``, ``calibration``) are named relative to it, with those names made absolute: a copy
    of it works from any folder (tests write variants of the shipped scenes so)."""
    path = Path(scene)
    if not path.is_absolute():
        path = SCENES_DIR / path
    folder = path.parent
    return _FILE_KEYS.sub(
        lambda m: f'{m.group(1)}{(folder / m.group(2)).resolve()}"', path.read_text()
    )
