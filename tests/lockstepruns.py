"""The system case of a scene on a lockstep plant, logged: for the lockstep tests."""

from __future__ import annotations

import csv
from pathlib import Path

from twin.runs.case import initial_config, run_case
from twin.runs.folder import CaseLog


def run_system(scene, folder: Path, plant):
    """Run the system case on ``plant`` (closed afterwards), logged to
    ``folder/system.csv``; the result and the CSV's rows."""
    try:
        with CaseLog(folder / "system.csv") as log:
            res = run_case(scene, "system", initial_config(scene), log=log, plant=plant)
    finally:
        plant.close()
    with (folder / "system.csv").open() as f:
        rows = list(csv.DictReader(f))
    return res, rows
