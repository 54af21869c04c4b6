"""The parts log: every part inspected against its drawing, one row in a SQLite database
that outlives runs (``runs/parts.sqlite`` by default).

A row is written when its part is done (its contour run, or the part left for not
matching its drawing, or the case over), in one transaction, by a thread of its own: the
case loop only hands the part over (a queue it never waits on) and never touches the
database. The database is in WAL mode and each row its own transaction, so a run killed
at any moment leaves every finished part's row and nothing half-written.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import queue
import sqlite3
import threading
from pathlib import Path

from control.errors import TwincellError

__all__ = ["COLUMNS", "PartsLog", "open_db", "open_parts_log", "parts_db_path", "read_rows"]

COLUMNS = (
    ("run", "TEXT"),
    ("case_name", "TEXT"),
    ("time_utc", "TEXT"),
    ("part_no", "INTEGER"),
    ("part", "TEXT"),
    ("drawing_file", "TEXT"),
    ("drawing_sha256", "TEXT"),
    ("x_mm", "REAL"),
    ("y_mm", "REAL"),
    ("yaw_deg", "REAL"),
    ("residual_mm", "REAL"),
    ("profile_max_mm", "REAL"),
    ("profile_rms_mm", "REAL"),
    ("profile_at_mm", "REAL"),
    ("profile_at_entity", "TEXT"),
    ("tolerance_mm", "REAL"),
    ("mode", "TEXT"),
    ("verdict", "TEXT"),
    ("ran", "INTEGER"),
    ("contour_done", "INTEGER"),
    ("D_drawing_max_mm", "REAL"),
    ("D_drawing_rms_mm", "REAL"),
    ("D_drawing_from", "TEXT"),
    ("D_part_max_mm", "REAL"),
    ("D_part_rms_mm", "REAL"),
    ("path_from", "TEXT"),
    ("holes", "INTEGER"),
    ("holes_found", "INTEGER"),
    ("holes_worst_mm", "REAL"),
    ("findings", "TEXT"),
)
"""The table ``parts``'s columns (besides its ``id``), in order: ``holes`` the drawing's,
``holes_found`` of them seen, ``holes_worst_mm`` the worst profile among those (signed),
``findings`` what was out of tolerance in words ("; " between; empty for a pass). A log
made before a column was added gets it on opening (empty in its old rows)."""

_SCHEMA = (
    "CREATE TABLE IF NOT EXISTS parts (id INTEGER PRIMARY KEY AUTOINCREMENT, "
    + ", ".join(f"{name} {kind}" for name, kind in COLUMNS)
    + ")"
)
_INSERT = (
    f"INSERT INTO parts ({', '.join(n for n, _ in COLUMNS)}) "
    f"VALUES ({', '.join('?' for _ in COLUMNS)})"
)


def open_db(path: Path) -> sqlite3.Connection:
    """The parts log at ``path``, made if new (WAL mode)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    con = sqlite3.connect(str(path), timeout=30.0)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=NORMAL")
    con.execute(_SCHEMA)
    have = {row[1] for row in con.execute("PRAGMA table_info(parts)")}
    for name, kind in COLUMNS:
        if name not in have:  # (a log from before the column)
            con.execute(f"ALTER TABLE parts ADD COLUMN {name} {kind}")
    con.commit()
    return con


def read_rows(
    path: Path, part: str | None = None, since: dt.datetime | None = None
) -> list[dict[str, object]]:
    """The log's rows in time order (``part``: only that part's; ``since``: from then)."""
    con = sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True, timeout=30.0)
    con.row_factory = sqlite3.Row
    try:
        sql, args = "SELECT * FROM parts WHERE 1 = 1", []
        if part is not None:
            sql += " AND part = ?"
            args.append(part)
        if since is not None:
            sql += " AND time_utc >= ?"
            args.append(since.astimezone(dt.UTC).isoformat(timespec="seconds"))
        return [dict(r) for r in con.execute(sql + " ORDER BY time_utc, id", args)]
    finally:
        con.close()


def _row(run: str, case: str, shot, accuracy, contour_done: bool) -> tuple:
    """One part's row: its inspection (``shot.inspection``) and, where its contour ran,
    the tool against the drawing (the robot's own feedback where there is a robot, else
    the twin's tool) and the part's true edge (twin runs)."""
    ins = shot.inspection
    pose = ins["pose"]
    holes = ins.get("holes", [])
    figures = accuracy.drawing_figures() if accuracy is not None else {}
    if figures.get("D_drawing_robot_max_mm") is not None:
        d_max, d_rms, d_from = (
            figures["D_drawing_robot_max_mm"],
            figures["D_drawing_robot_rms_mm"],
            "robot",
        )
    elif figures.get("D_drawing_max_mm") is not None:
        d_max, d_rms, d_from = figures["D_drawing_max_mm"], figures["D_drawing_rms_mm"], "twin"
    else:
        d_max = d_rms = d_from = None
    values = {
        "run": run,
        "case_name": case,
        "time_utc": dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds"),
        "part_no": shot.part_index + 1,
        "part": shot.part_name,
        "drawing_file": ins["drawing"]["file"],
        "drawing_sha256": ins["drawing"]["sha256"],
        "x_mm": pose["x_mm"],
        "y_mm": pose["y_mm"],
        "yaw_deg": pose["yaw_deg"],
        "residual_mm": ins["residual_mm"],
        "profile_max_mm": ins["profile_max_mm"],
        "profile_rms_mm": ins["profile_rms_mm"],
        "profile_at_mm": ins["at_s_mm"],
        "profile_at_entity": ins["at_entity"],
        "tolerance_mm": ins["tolerance_mm"],
        "mode": ins["mode"],
        "verdict": ins["verdict"],
        "ran": int(accuracy is not None),
        "contour_done": int(contour_done),
        "D_drawing_max_mm": d_max,
        "D_drawing_rms_mm": d_rms,
        "D_drawing_from": d_from,
        "D_part_max_mm": figures.get("D_part_max_mm"),
        "D_part_rms_mm": figures.get("D_part_rms_mm"),
        "path_from": shot.path_from,
        "holes": len(holes),
        "holes_found": sum(h["found"] for h in holes),
        "holes_worst_mm": max(
            (h["profile_max_mm"] for h in holes if h["found"]), key=abs, default=None
        ),
        "findings": "; ".join(ins.get("findings", [])),
    }
    return tuple(values[n] for n, _ in COLUMNS)


class PartsLog:
    """The parts log of one case: :meth:`part` hands a part over (never waits), a thread
    writes its row; :meth:`close` writes what is left and waits for it.

    Args:
        path: The database. run: The run's name (its folder). case: The case's.
    """

    def __init__(self, path: Path, run: str, case: str) -> None:
        self.path, self.run, self.case = Path(path), run, case
        open_db(self.path).close()  # (a database that cannot be made: said before the run)
        self.written = 0
        self.error: BaseException | None = None
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write, name="parts-log", daemon=True)
        self._thread.start()

    def part(self, shot, accuracy, contour_done: bool = True) -> None:
        """A part done: its capture (with its inspection) and its contour's figures
        (:class:`twin.case.accuracy.ContourAccuracy`; None: its path was not run)."""
        if shot.inspection is not None:
            self._q.put((shot, accuracy, contour_done))

    def _write(self) -> None:
        con = open_db(self.path)
        try:
            while (item := self._q.get()) is not None:
                try:
                    row = _row(self.run, self.case, *item)
                    with con:  # one transaction
                        con.execute(_INSERT, row)
                    self.written += 1
                except Exception as e:  # kept for close() to raise: the run goes on
                    self.error = e
        finally:
            con.close()

    def close(self) -> None:
        self._q.put(None)
        self._thread.join()
        if self.error is not None:
            raise TwincellError(f"the parts log {self.path}: {self.error}") from self.error


def parts_db_path(folder: Path, given: str | None) -> Path:
    """The parts log a run writes: ``given`` (``--parts-db``), else ``parts.sqlite``
    beside the run's folder (``runs/parts.sqlite`` for the runs under ``runs/``)."""
    return Path(given) if given else Path(folder).resolve().parent / "parts.sqlite"


@contextlib.contextmanager
def open_parts_log(path: Path | None, run: str, case: str, scene):
    """The case's :class:`PartsLog` at ``path``, closed however the case ends; None where
    nothing is logged: no ``path``, the held case (the paper's baseline, not
    production), or no part with a drawing."""
    if path is None or case == "held" or not any(p.check for p in scene.parts):
        yield None
        return
    log = PartsLog(path, run, case)
    try:
        yield log
    finally:
        log.close()
