"""The case loop: one case of a run on any plant (the twin, the devices in lockstep, or
the kinematic stand-in).

Each case (``held``: q7 fixed, the paper's baseline; ``system``: the relay moves q7)
streams the scene's path through the program device, segment by segment as they arrive
(and the camera's paths as its pictures are taken), runs the control cycle on the
plant's measurements every period, and logs every period and event as it goes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from control.cycle import ControlCycle
from control.errors import TwincellError
from control.events import Event, EventDetector
from control.path import SplinePath
from control.period import ControlPeriod
from control.program_device import ProgramDevice
from twin.case.admitting import _Admitting
from twin.case.ending import _ending, case_result_of
from twin.case.parts import PartsInTheLoop
from twin.case.period import _Periods
from twin.case.q7_planning import CasePlanner
from twin.case.record import PeriodRecorder
from twin.case.result import CaseResult, Q7Figures
from twin.case.segments import SegmentPreparer
from twin.case.setup import (
    CASES,
    _joint_envelope,
    _sampled_back_to_back,
    build_cycle,
    initial_config,
    scene_path,
    scene_relay,
)
from twin.case.upkeep import UpkeepBudget
from twin.files.scene import Scene
from twin.plants.base import Plant
from twin.plants.kinematic import KinematicPlant
from twin.runfolder.layout import CaseLog

__all__ = [
    "CASES",
    "CaseResult",
    "Plant",
    "build_cycle",
    "case_result_of",
    "initial_config",
    "run_case",
    "scene_path",
    "scene_relay",
]


def run_case(
    scene: Scene,
    case: str,
    config: tuple[int, int, int],
    log: CaseLog | None = None,
    events_file: Path | None = None,
    progress: Callable[[float], None] | None = None,
    plant: Plant | None = None,
    camera: str | None = None,
    parts: int | None = None,
    recording=None,
    parts_log=None,
) -> CaseResult:
    """Run one case on a plant, whose sensors give the measured q7 and the actual arm.

    Args:
        scene: The scene.
        case: "held" or "system".
        config: K for the whole run.
        log: Where each period's row goes (None: nowhere).
        events_file: JSON lines file to append each event to as it happens.
        progress: Called now and then with the fraction of the path done.
        plant: The physical cell (:class:`twin.plants.base.Plant`); None: the kinematic
            stand-in (the joints are their references, the measured q7 its reference of
            the period before).
        camera: Where the pictures come from: None or ``twin``, the twin's camera at
            the scene's times; ``device:N``, ``file:...``: a real camera or a
            recording, the parts planned as they arrive in view.
        parts: With a real ``camera``: stop watching after this many parts.
        recording: Where the case is recorded as it goes besides ``log``
            (:class:`twin.recording.CaseRecording`: every few periods, the events, the
            pictures, the path as it grows), or None.
        parts_log: Where each part inspected against its drawing goes when it is done
            (:class:`twin.partslog.PartsLog`), or None.
    """
    if case not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    plant = plant or KinematicPlant(scene)
    loop = _CaseLoop(scene, case, config, log, plant, camera, parts, recording, parts_log)
    ev_out = events_file.open("a", encoding="utf-8") if events_file else None
    try:
        return loop.run(ev_out, progress)
    finally:
        if ev_out is not None:
            ev_out.close()


class _CaseLoop(_Periods, _Admitting):
    """The state of one case as it runs (see :func:`run_case`)."""

    def __init__(
        self,
        scene: Scene,
        case: str,
        config: tuple[int, int, int],
        log: CaseLog | None,
        plant: Plant,
        camera: str | None = None,
        parts: int | None = None,
        recording=None,
        parts_log=None,
    ) -> None:
        c = scene.control
        self.parts_log = parts_log
        self._unlogged: list[tuple[list, object]] = []  # (contour row, its shot), by s
        self._held: list = []  # finished pictures waiting for a period with the time
        self._left_part = False  # a part was left since the last segment joined
        self.scene, self.case, self.config, self.log, self.plant = scene, case, config, log, plant
        self.detector = EventDetector(scene.limits, scene.robot.qd_max_rad_s, c.dt_s, scene.events)
        self.path = SplinePath()
        self.pd = ProgramDevice(
            self.path,
            c.tool_speed_m_s,
            c.dt_s,
            config,
            c.speed_ramp_s,
            c.path_accel_m_s2,
            joints=_joint_envelope(scene, config),
        )
        self.pending = list(scene.segments)
        # the scene's segments sampled once, back to back (their length estimates the
        # path's; the path takes them as they are while its end is theirs)
        total, self._sampled = _sampled_back_to_back(scene)
        self.result = CaseResult(case, path_length_m=total, dynamic=plant.dynamic)
        self.result.q7 = Q7Figures(c.dt_s, 0.1 * c.v7_m_s)
        # the belt's acceleration that slides a part on it (None: no belt, or no drive file)
        drive = scene.twin.q7_drive if scene.twin is not None else None
        self._slide_m_s2 = (
            drive.slide_accel_m_s2 if drive is not None and scene.axis.kind == "conveyor" else None
        )
        self._sliding = False
        self.t_max = self.pending[-1].arrive_s + 1.5 * total / c.tool_speed_m_s + 10.0
        self.folder = log.path.parent if log is not None else None
        self.parts = PartsInTheLoop(scene, plant, self.folder, case, camera, config, parts)
        if self.parts.last_capture_s is not None:
            self.t_max = max(self.t_max, self.parts.last_capture_s + 10.0)
        self.ev_out = None
        self.segments = SegmentPreparer() if plant.wall_clock else None
        # in real time, the path's upkeep when the period has the time for it
        self.upkeep = UpkeepBudget(plant.spare_s) if plant.wall_clock else None
        self.recording = recording
        self.recorder = PeriodRecorder(
            self.result, plant, log, scene.axis, recording, self._part_in_cell
        )
        self.period: ControlPeriod | None = None  # the PD, cycle and detector, once started
        self.planner = (
            CasePlanner(scene, config, background=plant.wall_clock) if case == "planned" else None
        )
        if self.planner is not None:  # (the record and the planner keep one list)
            self.result.plan_times_s = self.planner.times_s
        self.quiet_until_s = -math.inf  # no part or picture is due before (take_pictures)
        self._admit_from_s = -math.inf  # no segment can join before (admit, no thread)

    def start(self, q7_m: float) -> ControlCycle:
        """The plant brought to the path's first point; a fresh cycle for the run."""
        hold = self.case == "held"
        # The segments known from the start are prepared before the plant starts: building
        # their splines takes a few ms, more than a real-time period has to spare.
        self.admit(0.0, threaded=False)
        if self.planner is not None:
            self.planner.first(self.pd, q7_m)
        first = build_cycle(self.scene, self.config, hold).step(
            self.path.sample(0.0)[0], q7_m, q7_m
        )
        if first.q is None:
            raise TwincellError(f"{self.scene.path}: the first point is out of reach")
        self.plant.start(first.q, q7_m)
        return build_cycle(self.scene, self.config, hold)

    def run(self, ev_out, progress: Callable[[float], None] | None) -> CaseResult:
        """The case, period by period; however it ends (the path's end, a stop, an
        exception, Ctrl-C), the plant is brought to rest through its ``finish``."""
        self.ev_out = ev_out
        r = self.result
        reason: str | None = None
        try:
            reason = self._loop(progress)
            r.end_how = "completed" if r.completed else "stopped"
        except BaseException as e:
            r.end_how, reason = _ending(e)
            r.stopped_at_s = r.duration_s
            # the case's record goes up with the error: the caller writes it down
            e.case_result = r
            self.emit(Event("aborted", r.duration_s, None, reason))
            raise
        finally:
            r.end_reason = reason
            r.max_step_ratio = self.detector.max_step_ratio
            r.take_shaping(self.plant.shaper)
            if self.upkeep is not None:
                r.upkeep = self.upkeep.summary()
            if self.pd.accel_m_s2 is not None:
                r.tool_speed_min_m_s = self.pd.slowest_m_s
                r.tool_speed_min_at_m = self.pd.slowest_at_m
                r.tool_speed_min_cause = self.pd.slowest_cause()
            for row, shot in self._unlogged:  # the parts the case ended on
                self.parts_log.part(shot, row[9], contour_done=False)
            self._unlogged.clear()
            try:
                self.plant.finish(reason)
            finally:
                self.parts.close()
                if self.segments is not None:
                    self.segments.close()
                if self.planner is not None:
                    self.planner.close()
        if progress is not None:
            progress(r.s_reached_m / r.path_length_m)
        return r
