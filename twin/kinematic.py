"""Kinematic runs: the control cycle with joints following their references exactly.

Each case (``held``: q7 fixed, the paper's baseline; ``system``: the relay moves q7)
streams the scene's path through the program device, segment by segment as they
arrive, and logs every period to the run folder as it goes.
"""

from __future__ import annotations

import bisect
import dataclasses
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from control.configuration import choose_config
from control.cycle import ControlCycle
from control.errors import TwincellError
from control.events import Event, EventDetector
from control.path import SplinePath
from control.program_device import ProgramDevice
from control.relay import Relay
from twin.runlog import CaseLog
from twin.scene import Scene

__all__ = ["CASES", "CaseResult", "Plant", "build_cycle", "initial_config", "run_case"]

CASES = ("held", "system")


@dataclass
class CaseResult:
    """What one case did."""

    name: str
    completed: bool = False
    stopped_at_s: float | None = None
    duration_s: float = 0.0
    s_reached_m: float = 0.0
    path_length_m: float = 0.0
    q7_min_m: float = math.inf
    q7_max_m: float = -math.inf
    dry_periods: int = 0
    switch_periods: int = 0
    periods: int = 0
    max_step_ratio: float = 0.0
    events: list[Event] = field(default_factory=list)
    dynamic: bool = False
    D_max_mm: float = 0.0
    D_sum_sq_mm2: float = 0.0
    captures: list = field(default_factory=list)  # twin.capture.CaptureResult, in order
    # per part's contour: [part index, s start, s end, D max, sum of D^2, samples]
    contours: list[list] = field(default_factory=list)

    @property
    def capture(self):
        """The first capture (None without a camera)."""
        return self.captures[0] if self.captures else None

    def contour_figures(self) -> dict[str, object]:
        """D over the stretches where the tool is on a part's contour [mm]: all of them,
        and each part's (None without a contour, or where it was never reached)."""
        per_part = []
        n_all, sq_all, mx_all = 0, 0.0, 0.0
        for index, s0, s1, mx, sq, n in self.contours:
            per_part.append(
                {
                    "part": index + 1,
                    "s_m": [round(s0, 6), round(s1, 6)],
                    "samples": n,
                    "D_contour_max_mm": round(mx, 6) if n else None,
                    "D_contour_rms_mm": round(math.sqrt(sq / n), 6) if n else None,
                }
            )
            n_all, sq_all, mx_all = n_all + n, sq_all + sq, max(mx_all, mx)
        return {
            "D_contour_max_mm": round(mx_all, 6) if n_all else None,
            "D_contour_rms_mm": round(math.sqrt(sq_all / n_all), 6) if n_all else None,
            "contours": per_part,
        }

    def summary(self) -> dict[str, object]:
        by_kind: dict[str, list[float]] = {}
        for e in self.events:
            by_kind.setdefault(e.kind, []).append(round(e.time_s, 6))
        return {
            "completed": self.completed,
            "stopped_at_s": self.stopped_at_s,
            "duration_s": round(self.duration_s, 6),
            "periods": self.periods,
            "path_length_m": round(self.path_length_m, 6),
            "s_reached_m": round(self.s_reached_m, 6),
            "q7_range_m": [round(self.q7_min_m, 6), round(self.q7_max_m, 6)],
            "q7_moving_periods": self.switch_periods,
            "dry_periods": self.dry_periods,
            "max_joint_step_over_speed_limit": round(self.max_step_ratio, 6),
            "events": [e.as_dict() for e in self.events],
            "events_by_kind": by_kind,
            "dynamic": self.dynamic,
            "D_max_mm": round(self.D_max_mm, 6),
            "D_rms_mm": round(math.sqrt(self.D_sum_sq_mm2 / max(self.periods, 1)), 6),
            **self.contour_figures(),
            "capture": self.capture.summary() if self.capture is not None else None,
            "captures": [c.summary() for c in self.captures],
        }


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


def build_cycle(scene: Scene, config: tuple[int, int, int], hold_q7: bool) -> ControlCycle:
    """The scene's control cycle for configuration K (``hold_q7``: the baseline)."""
    c = scene.control
    relay = Relay(c.v7_m_s, c.deadband)
    return ControlCycle(
        scene.robot.geometry,
        scene.limits,
        c.thresholds,
        config,
        scene.axis,
        relay,
        c.dq7_m,
        c.dt_s,
        hold_q7=hold_q7,
    )


def run_case(
    scene: Scene,
    case: str,
    config: tuple[int, int, int],
    log: CaseLog | None = None,
    events_file: Path | None = None,
    progress: Callable[[float], None] | None = None,
    plant: Plant | None = None,
) -> CaseResult:
    """Run one case: kinematically (no plant: the joints are their references, the
    measured q7 is its reference of the period before), or on a plant (the twin), whose
    sensors give the measured q7 and the actual arm.

    Args:
        scene: The scene.
        case: "held" or "system".
        config: K for the whole run.
        log: Where each period's row goes (None: nowhere).
        events_file: JSON lines file to append each event to as it happens.
        progress: Called now and then with the fraction of the path done.
        plant: The physical cell (see :class:`Plant`), or None for a kinematic run.
    """
    if case not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    c = scene.control
    robot = scene.robot
    cycle = build_cycle(scene, config, hold_q7=(case == "held"))
    detector = EventDetector(scene.limits, robot.qd_max_rad_s, c.dt_s, scene.events)
    path = SplinePath()
    pd = ProgramDevice(path, c.tool_speed_m_s, c.dt_s, config, c.speed_ramp_s)
    pending = list(scene.segments)
    total_length = _total_length(scene)
    last_arrival = pending[-1].arrive_s
    t_max = last_arrival + 1.5 * total_length / c.tool_speed_m_s + 10.0
    captures = []
    if scene.vision is not None:
        from twin.capture import Capture

        # each part is photographed after it arrives; its path arrives then
        captures = [Capture(scene, i) for i in range(len(scene.parts))]
        t_max = max(t_max, captures[-1].time_s + 10.0)
    arrivals = [p.arrive_s for p in scene.parts]
    present: int | None = 0 if arrivals and arrivals[0] <= 0.0 else None
    arrived_q7 = [scene.q7_start_m] * len(arrivals)  # q7 when each part arrived
    show_part = getattr(plant, "show_part", None)
    if show_part is not None:
        show_part(present, scene.q7_start_m)
    result = CaseResult(case, path_length_m=total_length, dynamic=plant is not None)
    q7_meas = q7_ref = scene.q7_start_m
    axis = scene.axis
    R_cols = [tuple(float(axis.R_base_path[i][j]) for i in range(3)) for j in range(3)]
    px, py, pz = (float(v) for v in axis.p_base_path_m)
    cx, cy, cz = (axis.sign * float(v) for v in axis.direction)
    blank = [""] * 14
    no_robot = [""] * 10
    robot_row = getattr(plant, "robot_row", None)
    q_act: list[float] | None = None

    def admit(t_s: float) -> None:
        """Append the segments that have arrived by ``t_s``; finish the path after the
        last (unless the camera's path is still to come)."""
        while pending and pending[0].arrive_s <= t_s + 1e-12:
            path.append(pending.pop(0).waypoints)
            if not pending and not captures:
                path.finish()

    # The segments known from the start are prepared before the plant starts: building
    # their splines takes a few ms, more than a real-time period has to spare.
    admit(0.0)
    if plant is not None:
        first = cycle.step(path.sample(0.0)[0], q7_meas, q7_ref)
        if first.q is None:
            raise TwincellError(f"{scene.path}: the first point is out of reach")
        plant.start(first.q, q7_meas)
        cycle = build_cycle(scene, config, hold_q7=(case == "held"))
    prev_q: tuple[float, ...] | None = None
    inv_step = [1.0 / (v * c.dt_s) for v in robot.qd_max_rad_s]
    k = 0
    ev_out = events_file.open("a", encoding="utf-8") if events_file else None
    try:
        while True:
            t = k * c.dt_s
            admit(t)
            if len(arrivals) > 1 or present is None:
                now = bisect.bisect_right(arrivals, t + 1e-12) - 1
                if now >= 0 and now != present:  # the next part arrives, the last leaves
                    present = now
                    arrived_q7[now] = q7_meas
                    if show_part is not None:
                        show_part(now, q7_meas)
            while captures and t >= captures[0].time_s - 1e-12:
                cap = captures.pop(0)
                shot = cap.take(
                    _camera_image(scene, plant, prev_q, q7_meas, cap.index, arrived_q7[cap.index]),
                    t,
                    q7_meas,
                    log.path.parent if log is not None else None,
                    case,
                )
                shot = dataclasses.replace(shot, q7_arrive_m=arrived_q7[cap.index])
                approach, contour, ret = shot.segments
                path.append(approach)
                s0 = path.length_m
                path.append(contour)
                result.contours.append([cap.index, s0, path.length_m, 0.0, 0.0, 0])
                path.append(ret)
                if not pending and not captures:
                    path.finish()
                result.captures.append(shot)
                total_length = result.path_length_m = path.length_m
                t_max = max(t_max, t + 1.5 * total_length / c.tool_speed_m_s + 10.0)
            pd_out = pd.step()
            if plant is not None:
                q_act, q7_meas = plant.measure()
            out = cycle.step(pd_out.sample, q7_meas, q7_ref)
            result.periods = k + 1
            result.duration_s = t
            result.s_reached_m = pd_out.sample.s_m
            result.q7_min_m = min(result.q7_min_m, q7_meas)
            result.q7_max_m = max(result.q7_max_m, q7_meas)
            new_events: list[Event] = []
            if out.q is None:
                new_events.append(
                    EventDetector.boundary(
                        t, f"out of reach at s = {pd_out.sample.s_m:.4f} m; emergency stop"
                    )
                )
            else:
                new_events.extend(detector.update(t, out.q, q7_meas, out.J))
                if prev_q is not None:
                    q_now = out.q
                    for j in range(6):
                        ratio = abs(q_now[j] - prev_q[j]) * inv_step[j]
                        if ratio > result.max_step_ratio:
                            result.max_step_ratio = ratio
                prev_q = out.q
            for e in new_events:
                result.events.append(e)
                if ev_out is not None:
                    ev_out.write(json.dumps({"case": case, **e.as_dict()}) + "\n")
                    ev_out.flush()
            result.dry_periods += pd_out.dry
            result.switch_periods += out.switch_on
            smp = pd_out.sample
            on_contour = _contour_at(result.contours, smp.s_m)
            if plant is not None and q_act is not None:
                # The actual TCP in the path frame: R^T (TCP_base - p - s q7 c).
                bx, by, bz = plant.tcp_base().tolist()
                bx -= px + q7_meas * cx
                by -= py + q7_meas * cy
                bz -= pz + q7_meas * cz
                tcp = [Rt[0] * bx + Rt[1] * by + Rt[2] * bz for Rt in R_cols]
                D_mm = 1000.0 * math.dist(tcp, smp.r)
                result.D_max_mm = max(result.D_max_mm, D_mm)
                result.D_sum_sq_mm2 += D_mm * D_mm
                if on_contour is not None:
                    on_contour[3] = max(on_contour[3], D_mm)
                    on_contour[4] += D_mm * D_mm
                    on_contour[5] += 1
                actual = [*tcp, D_mm, *q_act, *plant.voltages(), *plant.currents()]
                actual += robot_row() if robot_row is not None else no_robot
            else:
                actual = [*smp.r, 0.0, *(out.q or (math.nan,) * 6), *blank, *no_robot]
            if log is not None:
                q = out.q if out.q is not None else (math.nan,) * 6
                log.row(
                    [
                        t,
                        smp.s_m,
                        *smp.r,
                        *smp.a,
                        *smp.b,
                        *q,
                        q7_meas,
                        out.q7_ref_m,
                        out.q7_velocity_m_s,
                        *out.J,
                        _finite(out.margin),
                        _finite(out.margin_plus),
                        int(out.switch_on),
                        int(pd_out.dry),
                        *actual,
                        0 if on_contour is None else on_contour[0] + 1,
                    ]
                )
            if out.q is None:
                result.stopped_at_s = t
                break
            if pd_out.done:
                result.completed = True
                break
            if t > t_max:
                result.stopped_at_s = t
                break
            if progress is not None and k % 500 == 0:
                progress(pd_out.sample.s_m / total_length)
            if plant is not None:
                plant.actuate(out.q, q7_ref, out.q7_velocity_m_s)
                reason = getattr(plant, "stop_reason", None)
                if reason is not None:
                    e = Event("safe_stop", t, None, reason)
                    result.events.append(e)
                    if ev_out is not None:
                        ev_out.write(json.dumps({"case": case, **e.as_dict()}) + "\n")
                        ev_out.flush()
                    result.stopped_at_s = t
                    break
            q7_ref = out.q7_ref_m
            if plant is None:
                q7_meas = q7_ref  # kinematic: the axis follows its reference exactly
            k += 1
    finally:
        if ev_out is not None:
            ev_out.close()
    if progress is not None:
        progress(result.s_reached_m / total_length)
    return result


class Plant(Protocol):
    """The physical side of a run (the twin, later the hardware)."""

    def start(self, q: tuple[float, ...], q7_m: float) -> None:
        """Place the arm at q1..q6 and the axis at q7, at rest."""

    def measure(self) -> tuple[list[float], float]:
        """The sensors now: actual q1..q6 [rad] and q7 [m]."""

    def actuate(self, q_ref: tuple[float, ...], q7_ref_m: float, q7_vel_m_s: float) -> None:
        """Drive towards the references for one control period."""

    def tcp_base(self) -> np.ndarray:
        """The actual TCP in the base frame [m], as last measured."""

    def voltages(self) -> list[float]:
        """Drive voltages q1..q7 [V]."""

    def currents(self) -> list[float]:
        """Drive currents q1..q7 [A]."""


def _contour_at(contours: list[list], s_m: float) -> list | None:
    """The entry of ``CaseResult.contours`` whose stretch the arc length s_m is on."""
    for st in contours:
        if st[1] <= s_m <= st[2]:
            return st
    return None


def _camera_image(
    scene: Scene,
    plant: Plant | None,
    q: tuple[float, ...] | None,
    q7_m: float,
    part: int,
    q7_arrive_m: float,
) -> np.ndarray:
    """The camera's BGR image now, of part ``part`` in the cell (arrived with the axis at
    ``q7_arrive_m``): the plant's own when it has one, else a twin cell put at the
    references (a kinematic run)."""
    render = getattr(plant, "render", None)
    if render is not None:
        return render()
    if scene.twin is None:
        raise TwincellError(f"{scene.path}: the camera needs the twin's [drives] to render")
    from twin.cell import Cell

    with Cell(scene, scene.twin) as cell:
        cell.reset(q if q is not None else (0.0,) * 6, q7_m)
        cell.show_part(part, q7_arrive_m)
        return cell.render()[:, :, ::-1].copy()


def _finite(v: float) -> float | str:
    return v if math.isfinite(v) else "inf"


def _total_length(scene: Scene) -> float:
    """The static segments' length back to back (an estimate for the progress bar and
    the time limit: the camera's paths come between them)."""
    path = SplinePath()
    for seg in scene.segments:
        w = seg.waypoints
        if path.length_m > 0 and all(np.allclose(r, path.r_list[-1]) for r in w.r):
            continue  # it only returns to where the last ended (a camera path comes between)
        path.append(w)
    return path.length_m


def progress_bar(label: str) -> Callable[[float], None]:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""
    tty = sys.stderr.isatty()

    def show(frac: float) -> None:
        if not tty:
            return
        frac = min(max(frac, 0.0), 1.0)
        n = int(30 * frac)
        sys.stderr.write(f"\r  {label:<7} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}%")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
