"""The case loop: one case of a run on any plant (the twin, the devices in lockstep, or
the kinematic stand-in).

Each case (``held``: q7 fixed, the paper's baseline; ``system``: the relay moves q7)
streams the scene's path through the program device, segment by segment as they arrive
(and the camera's paths as its pictures are taken), runs the control cycle on the
plant's measurements every period, and logs every period and event as it goes.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from control.configuration import choose_config
from control.cycle import ControlCycle
from control.errors import TwincellError
from control.events import Event, EventDetector
from control.joint_envelope import JointEnvelope
from control.path import PreparedSegment, SplinePath, prepare_segment
from control.period import GUARD, P_J, P_M, P_Q, P_Q7_REF, P_S, P_SW, P_V7, STOP, ControlPeriod
from control.program_device import ARM_Q7_M, ProgramDevice
from control.relay import Relay
from control.stream_core import DONE, DRY
from twin.camera.against_drawing import drawing_in_cell
from twin.case.accuracy import ContourAccuracy
from twin.case.parts import PartsInTheLoop
from twin.case.q7_planning import CasePlanner
from twin.case.record import PeriodRecorder
from twin.case.result import CaseResult, Q7Figures
from twin.case.segments import SegmentError, SegmentPreparer
from twin.files.scene import Scene
from twin.plants.base import Plant, reference_shaper
from twin.plants.kinematic import KinematicPlant
from twin.runfolder.layout import CaseLog
from twin.signals import FLAG, SignalStopError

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

CASES = ("held", "system", "planned")
"""The cases a run may hold: q7 held (the paper's baseline), moved by the relay (the
paper's system) and planned ahead with the relay its guard (:mod:`control.q7_plan`)."""


def initial_config(scene: Scene, stretch_m: float = 0.05) -> tuple[int, int, int]:
    """K from the scene, or chosen automatically over the first ``stretch_m`` of the path."""
    if scene.control.config is not None:
        return scene.control.config
    path = SplinePath()
    path.append(scene.segments[0].waypoints)
    n = int(np.searchsorted(path.s_list, stretch_m)) + 1
    r = scene.axis.to_base(np.asarray(path.r_list[:n]), scene.q7_start_m)
    a = scene.axis.rotate(np.asarray(path.a_list[:n]))
    b = scene.axis.rotate(np.asarray(path.b_list[:n]))
    return choose_config(scene.robot.geometry, scene.limits, r, a, b, scene.q7_start_m).config


def scene_relay(scene: Scene) -> Relay:
    """The scene's switch and relay (its deadband, dwell, hysteresis, acceleration and
    slope: :class:`control.relay.Relay`)."""
    c = scene.control
    return Relay(
        c.v7_m_s,
        c.deadband,
        dt_s=c.dt_s,
        dwell_s=c.reversal_dwell_s,
        hysteresis=c.direction_hysteresis,
        accel_m_s2=c.relay_accel_m_s2,
        slope_full=c.relay_slope_full,
    )


def build_cycle(scene: Scene, config: tuple[int, int, int], hold_q7: bool) -> ControlCycle:
    """The scene's control cycle for configuration K (``hold_q7``: the baseline)."""
    c = scene.control
    return ControlCycle(
        scene.robot.geometry,
        scene.limits,
        c.thresholds,
        config,
        scene.axis,
        scene_relay(scene),
        c.dq7_m,
        c.dt_s,
        hold_q7=hold_q7,
        q7_lead_s=c.arm_q7_lead_s,
    )


def _joint_envelope(scene: Scene, config: tuple[int, int, int]) -> JointEnvelope | None:
    """The arm's speed cap along the path (:mod:`control.joint_envelope`), from the
    limits the reference shaping keeps (the joints' speeds, their acceleration over
    ``[lockstep] accel_time_s``); None where the program device has no acceleration limit
    to brake for it with (the paper's constant speed)."""
    c = scene.control
    if c.path_accel_m_s2 is None:
        return None
    shaper = reference_shaper(scene, hardware=True)  # (its limits)
    return JointEnvelope(
        scene.robot.geometry,
        config,
        scene.axis,
        shaper.v_max,
        shaper.a_max,
        c.path_accel_m_s2,
        c.tool_speed_m_s,
        c.v7_m_s,
        2.0 * ARM_Q7_M,  # (the window's taken again once q7 has moved this far)
    )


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


class _CaseLoop:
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

    def admit(self, t_s: float, threaded: bool = True) -> None:
        """Append the segments that have arrived by ``t_s`` (those later than a picture
        whose path is still in the worker wait for it); finish the path after the last
        (unless a camera's path is still to come). On a wall clock (and ``threaded``) a
        segment is sampled in :attr:`segments`' thread, from before it arrives, and
        joins when ready."""
        if not self.pending or t_s < self._admit_from_s:
            return
        # a picture's path, due before what follows: what follows is sampled from the
        # end that path gives, once it has joined
        waiting = self.parts.waiting_since_s
        while self.pending:
            seg = self.pending[0]
            arrived = seg.arrive_s <= t_s + 1e-12
            if not arrived and self.segments is None:  # nothing to do before it arrives
                self._admit_from_s = seg.arrive_s - 1e-12
                break
            if waiting is not None and seg.arrive_s >= waiting - 1e-12:
                break
            try:
                if not self._admit_one(seg, arrived, threaded):
                    break
            except TwincellError as e:
                raise SegmentError(self._segment_name(seg), e) from e
            self.pending.pop(0)
            self._left_part = False
            if not self.pending and not self.parts.pending:
                self.path.finish()

    def _admit_one(self, seg, arrived: bool, threaded: bool) -> bool:
        """``seg`` joined the path, if it has arrived and (on a wall clock) its samples
        are ready; returns whether it joined."""
        end_r = self.path.end().r if arrived and self._left_part else None
        if end_r is not None:
            # the part before was left (its path not run): a segment that only brings the
            # tool back where it already is joins as nothing (elsewhere it is an error)
            there = np.linalg.norm(np.asarray(seg.waypoints.r) - end_r, axis=1) < 1e-9
            if there.all():
                return True
        sampled = self._sampled.get(id(seg))
        if sampled is not None and self.path.end_key == (
            sampled.start.segments,
            sampled.start.length_m,
        ):
            if arrived:
                self.path.attach(sampled)  # (the same as sampled now: the same end)
            return arrived
        if self.segments is None or not threaded:
            if arrived:
                self.path.append(seg.waypoints)
            return arrived
        prepared = self.segments.ready(self.path.end(), seg.waypoints)
        if prepared is None or not arrived:
            return False  # (the next period asks again: the same job, or the end moved)
        self.path.attach(prepared)
        return True

    def _part_in_cell(self) -> tuple[int, float] | None:
        """The scene's part in the cell now: (its index, q7 when it arrived [m])."""
        present = self.parts.present
        if present is None or present >= len(self.scene.parts):
            return None  # (none, or one a real camera saw: not the scene's)
        return present, self.parts.arrived_q7[present]

    def _segment_name(self, seg) -> str:
        """The scene's segment in words: its number, its points' labels, its time."""
        index = next(i for i, s in enumerate(self.scene.segments) if s is seg)
        labels = ", ".join(repr(x) for x in seg.waypoints.label if x) or "unlabelled"
        return f"segment {index + 1} of the scene ({labels}, due at {seg.arrive_s:g} s)"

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

    def take_pictures(self, t_s: float, q: list[float], q7_m: float) -> None:
        """The parts that arrive by ``t_s``, the pictures due (of the cell as it is: the
        joints at ``q``, the axis at ``q7_m``), and the paths that are ready, appended."""
        if t_s < self.quiet_until_s:
            return
        self.parts.arrive(t_s, q7_m)
        r, c = self.result, self.scene.control
        for done in self.parts.due(t_s, q, q7_m, self.path.end):
            for kind, at_s, detail in self.parts.take_events():
                self.emit(Event(kind, at_s, None, detail))
            end = self.path.end()
            start = done.prepared[0].start
            if (start.segments, start.length_m) != (end.segments, end.length_m):
                self.parts.again(done, end)  # the path grew meanwhile
                continue
            shot = dataclasses.replace(done.shot, path_at_s=t_s)
            if shot.mismatch and not self._mismatch(shot):
                self._left_part = True
                r.captures.append(shot)  # (the part is left: its path not run)
                if self.recording is not None:
                    self.recording.picture(shot)
                self.parts.accept(done)
                if self.parts_log is not None:
                    self.parts_log.part(shot, None, contour_done=False)
                if not self.pending and not self.parts.pending:
                    self.path.finish()
                continue
            approach, contour, ret = done.prepared
            self._left_part = False
            self.path.attach(approach)
            s0 = self.path.length_m
            self.path.attach(contour)
            row = [shot.part_index, s0, self.path.length_m, 0.0, 0.0, 0, 0.0, 0.0, 0]
            row.append(self._accuracy(shot))
            r.contours.append(row)
            if self.parts_log is not None and shot.inspection is not None:
                self._unlogged.append((row, shot))
            self.path.attach(ret)
            if not self.pending and not self.parts.pending:
                self.path.finish()
            r.captures.append(shot)
            if self.recording is not None:
                self.recording.picture(shot)
            for said in shot.narrow:  # what the vision could not resolve, in the record
                detail = f"part {shot.part_index + 1}: {said}"
                self.emit(Event("narrow_feature", shot.time_s, None, detail))
            self.parts.accept(done)
            r.path_length_m = self.path.length_m
            self.t_max = max(self.t_max, t_s + 1.5 * r.path_length_m / c.tool_speed_m_s + 10.0)
        for kind, at_s, detail in self.parts.take_events():
            self.emit(Event(kind, at_s, None, detail))
        if self.parts.watching:
            if self.parts.pending:  # no time limit while the camera still watches
                self.t_max = max(self.t_max, t_s + 10.0)
            elif not self.pending and not self.path.finished:
                self.path.finish()  # the source has ended: nothing more comes
        self.quiet_until_s = self.parts.quiet_until_s(t_s)

    def _mismatch(self, shot) -> bool:
        """A part out of its drawing's tolerance: the event; whether its path is run all
        the same (the part's ``on_mismatch``)."""
        ins = shot.inspection
        check = self.scene.parts[shot.part_index].check
        run = check is not None and check.on_mismatch == "run"
        tol = ins["tolerance_mm"]
        detail = (
            f"part {shot.part_index + 1} ({shot.part_name}) does not match its drawing "
            f"{ins['drawing']['file']}: " + "; ".join(ins["findings"]) + ", outside "
            f"+-{tol / 2:g} mm ({ins['mode']}); "
            + ("its path is run all the same (on_mismatch = run)" if run else "left, not run")
        )
        self.emit(Event("part_mismatch", shot.time_s, None, detail))
        return run

    def _accuracy(self, shot) -> ContourAccuracy | None:
        """The end-to-end figures' gatherer of a part's contour: against the scene's part
        where the twin's camera saw it (its outline known), else against the contour
        seen; None without a contour in metres."""
        if shot.contour_m is None or len(shot.contour_m) < 3:
            return None
        axis = self.scene.axis
        conveyor = axis.kind == "conveyor"
        q7_frame = shot.q7_arrive_m if conveyor else 0.0
        # the contour as it lay when the part arrived (on a belt it rode on since)
        found = np.asarray(shot.contour_m, dtype=float)
        if conveyor:
            found = found - (shot.q7_m - q7_frame) * np.asarray(axis.direction)
        true = None
        if not self.parts.watching and shot.seen is None:
            placed = self.scene.parts[shot.part_index]
            c, s_ = math.cos(placed.yaw_rad), math.sin(placed.yaw_rad)
            xy = np.asarray(placed.part.outline_m, dtype=float)
            true = xy @ np.array([[c, s_], [-s_, c]]) + np.asarray(placed.position_m[:2])
        drawing = None
        check = self.scene.parts[shot.part_index].check
        if shot.inspection is not None and check is not None:
            drawing = drawing_in_cell(check, shot.inspection["pose"])
            if conveyor:
                drawing = drawing - (shot.q7_m - q7_frame) * np.asarray(axis.direction)[:2]
        return ContourAccuracy(
            axis,
            q7_frame,
            true,
            found[:, :2],
            shot.z_top_m,
            shot.offset_m,
            shot.height_m,
            drawing,
        )

    def emit(self, e: Event) -> None:
        self.result.events.append(e)
        if self.ev_out is not None:
            self.ev_out.write(json.dumps({"case": self.case, **e.as_dict()}) + "\n")
            self.ev_out.flush()
        if self.recording is not None:
            said = e.as_dict()
            self.recording.event(said["time_s"], said)

    def events(self, t_s: float, bits: int, cells: list[float]) -> str | None:
        """The period's events (``bits``, ``cells``: :meth:`ControlPeriod.step`'s);
        returns why the motion must end here (the boundary, or an event the plant ends
        on)."""
        if bits & STOP:
            s_m = cells[P_S]
            e = EventDetector.boundary(t_s, f"out of reach at s = {s_m:.4f} m; emergency stop")
            self.emit(e)
            return e.detail
        ending = None
        for e in self.period.events(bits, t_s, cells):
            self.emit(e)
            if ending is None and e.kind in self.plant.ends_on:
                ending = f"{e.kind} of q{e.joint} at {t_s:.3f} s: this plant stops there"
        return ending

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

    def _loop(self, progress: Callable[[float], None] | None) -> str | None:
        """The periods; returns why the motion ended (None: the path's end)."""
        r, plant, dt = self.result, self.plant, self.scene.control.dt_s
        q7_meas = q7_ref = self.scene.q7_start_m
        self.period = period = ControlPeriod(self.pd, self.start(q7_meas), self.detector)
        if self.planner is not None:
            self.planner.begin(period)
            self._foreseen()
        record = self.recorder.record
        path_grew = self.recording.path_grew if self.recording is not None else None
        k = 0
        flag = FLAG
        while True:
            if flag.signum is not None:  # (a signal: the case ends here, in plain Python)
                flag.check()
            t = k * dt
            if self.pending:
                self.admit(t)
            # the sensors first: a picture taken now shows the belt where they read it
            q_act, q7_meas = plant.measure()
            self.take_pictures(t, q_act, q7_meas)
            if path_grew is not None:
                path_grew(t, self.path.r_list)
            bits = period.step(t, q7_meas, q7_ref)
            cells = period.per.tolist()
            if bits & STOP:
                period.stopped(q7_ref)  # (raises for a singular first pose)
            r.periods, r.duration_s, r.s_reached_m = k + 1, t, cells[P_S]
            if q7_meas < r.q7_min_m:
                r.q7_min_m = q7_meas
            if q7_meas > r.q7_max_m:
                r.q7_max_m = q7_meas
            ending = self.events(t, bits, cells) if bits & _EVENTFUL else None
            r.dry_periods += bits & DRY
            r.switch_periods += cells[P_SW] > 0.5
            record(cells, q_act)
            if self._unlogged and cells[P_S] >= self._unlogged[0][0][2]:
                row, shot = self._unlogged.pop(0)  # its contour is done
                self.parts_log.part(shot, row[9])
            if ending is not None and not bits & STOP:  # an event this plant ends on
                self.emit(Event("safe_stop", t, None, ending))
            if ending is not None or t > self.t_max:
                r.stopped_at_s = t
                return ending or "the time limit"
            if bits & DONE:
                r.completed = True
                return None
            if progress is not None and k % 500 == 0:
                progress(cells[P_S] / r.path_length_m)
            plant.actuate(tuple(cells[P_Q : P_Q + 6]), q7_ref, cells[P_V7])
            if plant.stop_reason is not None:
                self.emit(Event("safe_stop", t, None, plant.stop_reason))
                r.stopped_at_s = t
                return plant.stop_reason
            q7_ref = cells[P_Q7_REF]
            r.q7.add(q7_ref, cells[P_M], cells[P_J : P_J + 4], cells[P_V7], q7_meas)
            if self._slide_m_s2 is not None:
                self._part_slides(t)
            if self.planner is not None:
                self._plan(t, bits, cells, q7_ref)
            k += 1

    def _part_slides(self, t_s: float) -> None:
        """The event when the belt's acceleration passes what the part's friction on it
        holds (once each time it does, while a part is on the belt)."""
        a = self.result.q7.belt_accel_m_s2
        over = abs(a) > self._slide_m_s2
        if over and not self._sliding and self.parts.present is not None:
            detail = (
                f"the belt accelerates at {a:+.2f} m/s^2, more than the part's friction on it "
                f"holds ({self._slide_m_s2:.2f} m/s^2): part {self.parts.present + 1} slides"
            )
            self.emit(Event("part_slides", t_s, None, detail))
        self._sliding = over

    def _plan(self, t_s: float, bits: int, cells: list[float], q7_ref: float) -> None:
        """The planned case after its period: the guard's event when it took over, and a
        plan made anew where one is due (:class:`twin.case.q7_planning.CasePlanner`)."""
        r = self.result
        if bits & GUARD:
            self.emit(
                Event(
                    "q7_guard",
                    t_s,
                    None,
                    f"margin {cells[P_M]:+.4f} over its threshold under the plan at "
                    f"s = {cells[P_S]:.4f} m: the relay drives q7 until the next plan",
                )
            )
        if self.period.guarded:
            r.guard_periods += 1
        self.planner.after(
            self.period, t_s, cells[P_S], q7_ref, cells[P_V7], cells[P_SW] > 0.5, bool(bits & GUARD)
        )
        self._foreseen()

    def _foreseen(self) -> None:
        """A ``plan_predicts`` event for each event a new plan still meets: its kind and
        joint, where the plan expects it (``at_s``), and the q7 speed that would have
        avoided it (:class:`twin.case.q7_planning.Predicted`)."""
        v7 = self.scene.control.v7_m_s
        for t_s, at_s, p in self.planner.take_foreseen():
            e = p.event
            v = p.avoided_at_m_s
            if v is not None:
                speed = f"q7 at {v:.4g} m/s ({v / v7:.3g} x v7) avoids it"
            else:
                speed = f"no q7 speed up to {p.tried_m_s:.4g} m/s avoids it"
            detail = (
                f"the plan meets {e.kind}"
                + (f" of q{e.joint}" if e.joint is not None else "")
                + f" at s = {e.s_m:.4f} m, in {at_s - t_s:.2f} s ({e.what}); {speed}"
            )
            self.emit(Event("plan_predicts", t_s, e.joint, detail, at_s=at_s, predicts=e.kind))


_EVENTFUL = ~(DRY | DONE)  # a period's bits when it has events (or stops)


def _ending(e: BaseException) -> tuple[str, str]:
    """How a case that raised ``e`` ended (a signal's: ``interrupted``, Ctrl-C;
    ``terminated``, SIGTERM; ``hung_up``, SIGHUP; ``error``: anything else), and why, in
    words."""
    if isinstance(e, SignalStopError):
        return e.how, str(e)
    if isinstance(e, KeyboardInterrupt):  # (a caller without twin.signals' handlers)
        return "interrupted", "interrupted (Ctrl-C)"
    return "error", f"{type(e).__name__}: {e}"


def case_result_of(e: BaseException) -> CaseResult | None:
    """The record of the case that ``e`` ended (:func:`run_case` hands it up on the
    error it raises), or None when the error came before the case's loop."""
    return getattr(e, "case_result", None)


def scene_path(scene: Scene) -> SplinePath:
    """The scene's own segments as one finished path (no camera's path between them):
    what a study of the path alone, a benchmark or a test plans over."""
    path = SplinePath()
    _, sampled = _sampled_back_to_back(scene)
    for seg in scene.segments:
        if id(seg) in sampled:
            path.attach(sampled[id(seg)])
    path.finish()
    return path


def _sampled_back_to_back(scene: Scene) -> tuple[float, dict[int, PreparedSegment]]:
    """The static segments' length back to back (an estimate for the progress bar and
    the time limit: the camera's paths come between them), and each segment so sampled
    by its ``id`` (a segment that only returns to where the last ended, a camera's path
    coming between, is left out)."""
    path = SplinePath()
    sampled: dict[int, PreparedSegment] = {}
    for seg in scene.segments:
        w = seg.waypoints
        if path.length_m > 0 and all(np.allclose(r, path.r_list[-1]) for r in w.r):
            continue  # it only returns to where the last ended (a camera path comes between)
        prepared = prepare_segment(path.end(), w)
        path.attach(prepared)
        sampled[id(seg)] = prepared
    return path.length_m, sampled
