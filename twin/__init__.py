"""The cell's digital twin and the orchestration of runs: scene, robot and part files,
the PyBullet cell with its drives, kinematic and dynamic runs, the command line.

The names below load their module on first use, so ``import twin`` (and the command
line) does not pay for PyBullet until a twin is built.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "Cell": "twin.cell",
    "CellSettings": "twin.scene",
    "DataFileError": "twin.tomlread",
    "DriveSettings": "twin.drives",
    "Drives": "twin.drives",
    "Part": "twin.parts",
    "RobotDescription": "twin.robot",
    "Scene": "twin.scene",
    "TwinPlant": "twin.dynamic",
    "load_part": "twin.parts",
    "load_robot": "twin.robot",
    "load_scene": "twin.scene",
    "run_case": "twin.kinematic",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'twin' has no attribute {name!r}")
