"""What a case writes to, and the one way a case is run into them: its CSV and events
(:class:`twin.runfolder.layout.CaseLog`), its MCAP recording (:mod:`twin.recording`) and
the parts log (:mod:`twin.partslog`), each closed however the case ends."""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass
from pathlib import Path

from twin.case.loop import case_result_of, run_case
from twin.case.result import CaseResult
from twin.partslog import open_parts_log
from twin.runfolder.layout import CaseLog

__all__ = ["CaseSinks", "Recording", "case_summary", "run_case_into"]

log = logging.getLogger("twincell.run")


@dataclass(frozen=True)
class Recording:
    """How a case is recorded, as plain data a worker process takes: every ``every``-th
    period, served live on ``live`` (host, port) or not, times from the wall clock
    (lockstep) or the simulated one."""

    case: str
    every: int
    live: tuple[str, int] | None
    wall_clock: bool


@dataclass(frozen=True)
class CaseSinks:
    """Where one case writes: the run ``folder`` (its CSV, the run's events.jsonl, its
    MCAP where ``recording``), the parts log ``parts_db`` (None: none)."""

    folder: Path
    recording: Recording | None = None
    parts_db: Path | None = None


@contextlib.contextmanager
def _open_recording(folder: Path, settings: Recording | None, scene):
    """The case's recording (:class:`twin.recording.CaseRecording`) as ``settings`` say,
    closed however the case ends; None without settings."""
    if settings is None:
        yield None
        return
    from twin.recording import CaseRecording

    rec = CaseRecording(
        scene,
        settings.case,
        folder / f"{settings.case}.mcap",
        settings.every,
        settings.live,
        settings.wall_clock,
    )
    if rec.port is not None:
        host = settings.live[0]
        log.info(f"  live view of the {settings.case} case: ws://{host}:{rec.port} (Foxglove)")
    try:
        yield rec
    finally:
        rec.close()


def run_case_into(
    sinks: CaseSinks,
    scene,
    case: str,
    config: tuple[int, int, int],
    plant=None,
    camera: str | None = None,
    parts: int | None = None,
    progress=None,
) -> tuple[CaseResult | None, dict | None, BaseException | None]:
    """``case`` of ``scene`` on ``plant`` (None: kinematic) into ``sinks``: its result
    (None where it ended without one), what its recording said on closing
    (:meth:`twin.recording.CaseRecording.close`'s, or None), and the error that ended it
    (None: it ran to its end). However it ended, everything it wrote is closed."""
    recorded = None
    folder = sinks.folder
    try:
        with (
            CaseLog(folder / f"{case}.csv") as case_log,
            _open_recording(folder, sinks.recording, scene) as rec,
            open_parts_log(sinks.parts_db, folder.name, case, scene) as parts_log,
        ):
            try:
                result = run_case(
                    scene,
                    case,
                    config,
                    case_log,
                    folder / "events.jsonl",
                    progress,
                    plant,
                    camera,
                    parts,
                    rec,
                    parts_log,
                )
            finally:
                recorded = rec.close() if rec is not None else None
    except BaseException as e:  # (its record, if it has one, comes back with it)
        return case_result_of(e), recorded, e
    return result, recorded, None


def case_summary(result: CaseResult, recorded: dict | None) -> dict:
    """A case's entry in summary.json: its result's figures and its recording's."""
    out = result.summary()
    if recorded is not None:
        out["recording"] = recorded
    return out
