"""The run folder: time series written incrementally, events as they happen, a summary.

Layout (a documented format users script against; keys and columns are only added):

- ``held.csv``, ``system.csv`` (and ``planned.csv``, the planned q7's case): one row
  per control period (see :data:`CSV_COLUMNS`), flushed every ``FLUSH_ROWS`` rows, so an
  interrupted run leaves what it had (a run killed outright in the middle of a write
  may leave its last line cut short: :func:`case_rows` leaves it out);
- ``events.jsonl``: one JSON object per event, ``case`` added, written as it happens;
- ``summary.json``: ``run_cases`` (the cases the run holds, ``lead_case`` the one that
  leads), ``cases.held``, ``cases.system`` (``cases.planned``), each with
  ``completed``, ``events`` (``kind``, ``time_s``, ``joint`` where it applies),
  ``events_by_kind``, ``q7_range_m``, ``q7`` (how q7 moved) and more; rewritten after
  each case, ``finished`` false until the end;
- ``*.png``: the figures.
"""

from __future__ import annotations

import array
import csv
import io
import json
import os
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from twin.runfolder.cells import EMPTY, format_rows

__all__ = [
    "CASES",
    "CSV_COLUMNS",
    "CSV_GROUPS",
    "CaseLog",
    "case_rows",
    "new_run_folder",
    "write_json",
]

CASES = ("held", "system", "planned")
"""A run's cases, each a CSV of its own: q7 held, moved by the relay, planned ahead."""

_XYZ = ("x", "y", "z")

CSV_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("t_s", ("t_s",)),
    ("s_m", ("s_m",)),
    ("r", tuple(f"{c}_m" for c in _XYZ)),
    ("a", ("ax", "ay", "az")),
    ("b", ("bx", "by", "bz")),
    ("q", tuple(f"q{i}_rad" for i in range(1, 7))),
    ("q7_m", ("q7_m",)),
    ("q7_ref_m", ("q7_ref_m",)),
    ("q7_vel_m_s", ("q7_vel_m_s",)),
    ("J", ("J1", "J2", "J3", "J4")),
    ("margin", ("margin",)),
    ("margin_plus", ("margin_plus",)),
    ("switch", ("switch",)),
    ("dry", ("dry",)),
    ("r_act", tuple(f"{c}_act_m" for c in _XYZ)),
    ("D_mm", ("D_mm",)),
    ("q_act", tuple(f"q{i}_act_rad" for i in range(1, 7))),
    ("U", tuple(f"U{i}_V" for i in range(1, 8))),
    ("I", tuple(f"I{i}_A" for i in range(1, 8))),
    (
        "devices",
        (
            *(f"q{i}_robot_rad" for i in range(1, 7)),
            "div_rad",
            "div_tcp_mm",
            "div_rot_deg",
            "q7_conveyor_m",
            "div_q7_mm",
        ),
    ),
    ("contour_part", ("contour_part",)),
    ("robot", ("D_robot_mm", "robot_ccount", "robot_tcount")),
    ("D_part_mm", ("D_part_mm",)),
    ("q7_reversals", ("q7_reversals",)),
)
"""The per-case CSV's columns in named groups, in order: a row is written by group name
(:meth:`CaseLog.row`), never by position."""

CSV_COLUMNS = [c for _, cols in CSV_GROUPS for c in cols]
"""Columns of the per-case CSV; x_m, y_m, z_m, a and b are the reference in the path frame;
``*_act`` the twin's actual TCP (path frame) and joints, D_mm their distance from the
reference, U and I the drives' voltages and currents (empty in kinematic runs, where the
actual equals the reference); ``*_robot`` the real robot's feedback in lockstep, with
``div_rad`` its largest joint difference from the twin as it was at the feedback's lag
(q4 and q6 aside near the wrist's singular pose), ``div_tcp_mm`` their TCP distance and
``div_rot_deg`` the angle between their tools' orientations
(:mod:`twin.plants.monitor`), ``q7_conveyor_m`` the conveyor board's measured q7 and
``div_q7_mm`` its distance from the twin's (empty where there is no such hardware);
``contour_part`` the number (from 1) of the part whose contour the reference is on, 0 elsewhere;
``D_robot_mm`` the distance from the reference of the tool where the real robot's own
feedback puts it, ``robot_ccount`` and ``robot_tcount`` the counters of its controller's
reply (empty without a robot); ``D_part_mm`` the twin's tool against the part's true
outline, less the tool's offset and height (:mod:`twin.case.accuracy`; on a contour
whose part's outline is known, else empty); ``q7_reversals`` the reversals of q7's
velocity reference so far (a tenth of v7 one way to a tenth the other:
:class:`twin.case.result.Q7Figures`)."""

FLUSH_ROWS = 10
"""Rows kept before they are written: formatting a row costs 40-60 us on a slow machine,
so a real-time loop writes a few at a time (0.4 ms every 10 periods), not a second's
worth in one period (200 rows took 8-12 ms, more than a period)."""
_INTEGER_COLUMNS = frozenset(
    {"switch", "dry", "contour_part", "robot_ccount", "robot_tcount", "q7_reversals"}
)
_WHOLE = np.array([c in _INTEGER_COLUMNS for c in CSV_COLUMNS])
_GROUP_CELLS = [(name, cols, [EMPTY] * len(cols)) for name, cols in CSV_GROUPS]
_NUMBERS = (float, int, np.floating, np.integer)


class CaseLog:
    """Incremental CSV of one case; use as a context manager.

    A row's numbers go to nine significant digits (``%.9g``), the integer columns'
    (``switch``, ``dry``, ``contour_part``, the robot's counters) whole; an empty cell
    is :data:`twin.runfolder.cells.EMPTY` (or None, or left out, in :meth:`row`). The rows
    are kept as numbers and written every ``FLUSH_ROWS`` rows (and at the end, however
    the case ends) by one compiled call (:mod:`twin.runfolder.cells`)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file = self.path.open("wb")
        self._file.write((",".join(CSV_COLUMNS) + "\r\n").encode())
        self._cells = array.array("d")
        self._pending = 0

    def cells(self, values: list[float]) -> None:
        """One row, its cells in :data:`CSV_COLUMNS` order: numbers, or ``EMPTY``."""
        if len(values) != len(CSV_COLUMNS):
            raise ValueError(f"a row has {len(CSV_COLUMNS)} cells, got {len(values)}")
        try:  # (all or nothing: a bad cell leaves the cells as they were)
            self._cells.fromlist(values if type(values) is list else list(values))
        except TypeError as e:
            raise ValueError(f"a row's cells are numbers or EMPTY: {e}") from e
        self._pending += 1
        if self._pending >= FLUSH_ROWS:
            self.flush()

    def row(self, **groups: object) -> None:
        """One row, by the group names of :data:`CSV_GROUPS`: a number for a one-column
        group, a sequence for the others, and for ``devices`` and ``robot`` a dict by
        column name. A group left out (or None, or a short sequence) leaves its cells
        empty; a text cell is written as it is (quoted where the CSV needs it)."""
        values: list[object] = []
        for name, cols, empty in _GROUP_CELLS:
            v = groups.pop(name, None)
            if v is None:
                values += empty
            elif type(v) is dict:
                values += [v.get(c, EMPTY) for c in cols]
            elif len(cols) == 1 and not isinstance(v, (list, tuple)):
                values.append(v)
            else:
                n = len(values)
                values += v
                values += empty[: len(cols) - (len(values) - n)]
        if groups:
            raise ValueError(f"unknown CSV groups: {', '.join(sorted(groups))}")
        values = [EMPTY if v is None else v for v in values]
        if all(isinstance(v, _NUMBERS) for v in values):
            self.cells(values)
            return
        self.flush()  # a row with text: the csv module's quoting, after the rows before
        text = io.StringIO()
        numeric = np.array([v if isinstance(v, _NUMBERS) else EMPTY for v in values])
        numbers = format_rows(numeric, _WHOLE).decode().rstrip("\r\n").split(",")
        texts = [v if isinstance(v, str) else t for v, t in zip(values, numbers, strict=True)]
        csv.writer(text).writerow(texts)
        self._file.write(text.getvalue().encode())

    def flush(self) -> None:
        """The rows kept so far to the file, and the file to the disk's cache."""
        if self._pending:
            cells, self._cells, self._pending = self._cells, array.array("d"), 0
            self._file.write(format_rows(np.frombuffer(cells, dtype=np.float64), _WHOLE))
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            try:
                self.flush()
            finally:
                self._file.close()

    def __enter__(self) -> CaseLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def case_rows(path: Path) -> list[list[str]]:
    """A case's CSV as rows of cells, the header first; a last line without its line end
    left out (a run killed outright in the middle of a write: Linux ends a write at a
    page's edge when a fatal signal comes, so the last row can stop anywhere, in the
    middle of a number too)."""
    data = Path(path).read_bytes()
    if data and not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
    return list(csv.reader(io.StringIO(data.decode("utf-8"), newline="")))


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (a reader never sees half a file)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def new_run_folder(scene_name: str, root: Path = Path("runs")) -> Path:
    """A new folder name under ``root``: the scene's name and the time, made unique."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{scene_name}-{stamp}"
    folder, n = base, 1
    while folder.exists():
        n += 1
        folder = base.with_name(f"{base.name}-{n}")
    return folder
