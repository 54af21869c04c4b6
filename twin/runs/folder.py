"""The run folder: time series written incrementally, events as they happen, a summary.

Layout (a documented format users script against; keys and columns are only added):

- ``held.csv``, ``system.csv``: one row per control period (see :data:`CSV_COLUMNS`),
  flushed every ``FLUSH_ROWS`` rows, so an interrupted run leaves what it had;
- ``events.jsonl``: one JSON object per event, ``case`` added, written as it happens;
- ``summary.json``: ``cases.held`` and ``cases.system``, each with ``completed``,
  ``events`` (``kind``, ``time_s``, ``joint`` where it applies), ``events_by_kind``,
  ``q7_range_m`` and more; rewritten after each case, ``finished`` false until the end;
- ``*.png``: the figures.
"""

from __future__ import annotations

import csv
import json
import os
import re
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CSV_COLUMNS", "CSV_GROUPS", "CaseLog", "new_run_folder", "write_json"]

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
            "q7_conveyor_m",
            "div_q7_mm",
        ),
    ),
    ("contour_part", ("contour_part",)),
    ("robot", ("D_robot_mm", "robot_ccount", "robot_tcount")),
    ("D_part_mm", ("D_part_mm",)),
)
"""The per-case CSV's columns in named groups, in order: a row is written by group name
(:meth:`CaseLog.row`), never by position."""

CSV_COLUMNS = [c for _, cols in CSV_GROUPS for c in cols]
"""Columns of the per-case CSV; x_m, y_m, z_m, a and b are the reference in the path frame;
``*_act`` the twin's actual TCP (path frame) and joints, D_mm their distance from the
reference, U and I the drives' voltages and currents (empty in kinematic runs, where the
actual equals the reference); ``*_robot`` the real robot's feedback in lockstep, with
``div_rad`` its largest joint difference from the twin and ``div_tcp_mm`` their TCP
distance, ``q7_conveyor_m`` the conveyor board's measured q7 and ``div_q7_mm`` its
distance from the twin's (empty where there is no such hardware); ``contour_part`` the
number (from 1) of the part whose contour the reference is on, 0 elsewhere;
``D_robot_mm`` the distance from the reference of the tool where the real robot's own
feedback puts it, ``robot_ccount`` and ``robot_tcount`` the counters of its controller's
reply (empty without a robot); ``D_part_mm`` the twin's tool against the part's true
outline, less the tool's offset and height (:mod:`twin.runs.accuracy`; on a contour
whose part's outline is known, else empty)."""

FLUSH_ROWS = 200
_GROUP_CELLS = [(name, cols, [""] * len(cols)) for name, cols in CSV_GROUPS]
_NEEDS_QUOTES = re.compile(r'[,"\r\n]')  # a text cell the CSV must quote


def _cell_format(t: type) -> str:
    """A CSV cell's format by its value's type: text as it is, integers whole (a
    controller's 32-bit counter has ten digits), other numbers to 9 significant."""
    if t is str:
        return "%s"
    if issubclass(t, (int, np.integer)):
        return "%d"
    return "%.9g"


class CaseLog:
    """Incremental CSV of one case; use as a context manager."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file = self.path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(CSV_COLUMNS)
        self._pending = 0
        # One format for a whole row, by the types of its cells (numbers %.9g, text and
        # empty cells as they are): several times faster than a value at a time, which
        # matters at a row per millisecond of simulation. A run has a handful of them.
        self._formats: dict[tuple[type, ...], tuple[str, tuple[int, ...]]] = {}

    def row(self, **groups: object) -> None:
        """One row, by the group names of :data:`CSV_GROUPS`: a number for a one-column
        group, a sequence for the others, and for ``devices`` a dict by column name. A
        group left out (or None, or a short sequence) leaves its cells empty."""
        values: list[object] = []
        for name, cols, empty in _GROUP_CELLS:
            v = groups.pop(name, None)
            if v is None:
                values += empty
            elif type(v) is dict:
                values += [v.get(c, "") for c in cols]
            elif len(cols) == 1 and not isinstance(v, (list, tuple)):
                values.append(v)
            else:
                n = len(values)
                values += v
                values += empty[: len(cols) - (len(values) - n)]
        if groups:
            raise ValueError(f"unknown CSV groups: {', '.join(sorted(groups))}")
        types = tuple(map(type, values))
        entry = self._formats.get(types)
        if entry is None:
            texts = tuple(i for i, t in enumerate(types) if t is str)
            entry = self._formats[types] = (",".join(map(_cell_format, types)) + "\r\n", texts)
        fmt, texts = entry
        if any(_NEEDS_QUOTES.search(values[i]) for i in texts if values[i]):
            self._writer.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in values])
        else:
            self._file.write(fmt % tuple(values))
        self._pending += 1
        if self._pending >= FLUSH_ROWS:
            self._file.flush()
            self._pending = 0

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()

    def __enter__(self) -> CaseLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
