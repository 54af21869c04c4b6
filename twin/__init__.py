"""The cell's digital twin and the orchestration of runs, one room per concern:

- :mod:`twin.files`: scene, robot and part files (the TOML layer);
- :mod:`twin.sim`: the PyBullet cell, its URDFs, meshes and drives, the camera's render;
- :mod:`twin.plants`: the :class:`~twin.plants.base.Plant` protocol and its plants (the
  twin alone, the kinematic stand-in, the devices in lockstep with the twin);
- :mod:`twin.runs`: the case loop, case results, the camera in the loop, the run folder,
  the orchestration of ``twincell run``;
- :mod:`twin.report`: every figure, and the report page;
- :mod:`twin.cli.parser`: the command line.

The names below load their module on first use, so ``import twin`` (and the command
line) does not pay for PyBullet until a twin is built.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "Cell": "twin.sim.cell",
    "CellSettings": "twin.files.tables",
    "DataFileError": "twin.files.toml",
    "DriveSettings": "twin.files.drives",
    "Drives": "twin.sim.drives",
    "KinematicPlant": "twin.plants.kinematic",
    "LockstepPlant": "twin.plants.lockstep",
    "Part": "twin.files.part",
    "Plant": "twin.plants.base",
    "RobotDescription": "twin.files.robot",
    "RunOptions": "twin.runs.options",
    "Scene": "twin.files.scene",
    "TwinPlant": "twin.plants.twin",
    "inspect_run": "twin.report.page",
    "load_part": "twin.files.part",
    "load_robot": "twin.files.robot",
    "load_scene": "twin.files.scene",
    "run_case": "twin.case.loop",
    "run_scene": "twin.runs.scene_run",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'twin' has no attribute {name!r}")
