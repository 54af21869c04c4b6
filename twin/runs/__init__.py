"""Runs: the case loop on any plant (:func:`run_case`), what a case did
(:class:`CaseResult`), the camera in the loop, the run folder (rows written by name),
and the orchestration of ``twincell run`` (:func:`run_scene`)."""

from twin.runs.case import CASES, build_cycle, initial_config, run_case
from twin.runs.folder import CSV_COLUMNS, CSV_GROUPS, CaseLog, new_run_folder, write_json
from twin.runs.result import CaseResult

__all__ = [
    "CASES",
    "CSV_COLUMNS",
    "CSV_GROUPS",
    "CaseLog",
    "CaseResult",
    "build_cycle",
    "initial_config",
    "new_run_folder",
    "run_case",
    "write_json",
]
