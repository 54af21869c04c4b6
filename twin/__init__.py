"""The cell's digital twin and its runs, one room per concern, floors one way (each
imports only rooms above it in this list; nothing imports the command line):

- :mod:`twin.files`: scene, robot and part files (the TOML layer);
- :mod:`twin.sim`: the PyBullet cell, its URDFs, meshes and drives, the camera's render;
- :mod:`twin.plants`: the :class:`~twin.plants.base.Plant` protocol and its plants (the
  twin alone, the kinematic stand-in, the devices in lockstep with the twin);
- :mod:`twin.runfolder`: the run folder's format (its files, the CSV's columns);
- :mod:`twin.camera`: the camera in the loop (pictures to tool paths, in a worker);
- :mod:`twin.case`: one case, period by period (set-up, admitting, periods, ending);
- :mod:`twin.recording`, :mod:`twin.partslog`: the outputs (MCAP, the parts log);
- :mod:`twin.report`: every figure and the report page, read from run folders;
- :mod:`twin.runs`: the run, :func:`run_scene` with :class:`RunOptions`: the cases one
  by one or side by side into a run folder; it prints nothing;
- :mod:`twin.campaigns`: executors, the fault and model-error campaigns, the studies,
  each with its page; they reach the run through the names below only;
- :mod:`twin.cli`: the command line, the only place argparse lives.

The names below load their module on first use, so ``import twin`` (and the command
line) does not pay for PyBullet until a twin is built.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "CaseResult": "twin.case.result",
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
    "initial_config": "twin.case.setup",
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
