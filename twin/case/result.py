"""What one case of a run did (:class:`CaseResult`), and its figures for summary.json."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from control.events import Event
from control.q7_foresight import unannounced
from twin.case.accuracy import percentile

__all__ = ["CaseResult", "Q7Figures"]


@dataclass
class Q7Figures:
    """How q7's reference moved over a case, a period at a time (:meth:`add`), and the
    worst margin: the figures that compare the relay with the plan.

    A reversal is the velocity reference going from at least ``threshold_m_s`` one way
    to at least that the other (10 % of v7: what a motor feels, not a dither about 0);
    the belt's acceleration is the measured q7's second difference over
    :data:`ACCEL_WINDOW` periods (an encoder's count is 52 um: over one period its
    rounding alone reads as 1 m/s^2)."""

    dt_s: float
    threshold_m_s: float = 0.0
    worst_margin: float = -math.inf  # the largest m = max_i (J_i - J_ith) of the run
    # the largest of each indicator J1..J4 (J3 near 1: q5 near 0, the wrist's singular pose)
    J_max: list[float] = field(default_factory=lambda: [-math.inf] * 4)
    travel_m: float = 0.0
    reversals: int = 0
    reversal_gap_min_s: float = math.inf  # the shortest time between two reversals
    speed_peak_m_s: float = 0.0
    accel_peak_m_s2: float = 0.0  # the reference's, period to period
    belt_accel_m_s2: float = 0.0  # the measured q7's now (over ACCEL_WINDOW periods)
    belt_accel_peak_m_s2: float = 0.0
    periods: int = 0
    _last: float = math.nan
    _speed: float = 0.0
    _dir: int = 0
    _reversal_at: int = -1
    _measured: list[float] = field(default_factory=list)

    def add(
        self, q7_ref_m: float, margin: float, J: list[float], v_ref_m_s: float, q7_m: float
    ) -> None:
        """One period: q7's next reference [m], the margin, J1..J4, the velocity
        reference [m/s] and the measured q7 [m]."""
        if margin > self.worst_margin and margin != math.inf:
            self.worst_margin = margin
        jm = self.J_max
        for i in range(4):
            if jm[i] < J[i] <= 1.0:  # (a pose not found: no indicator)
                jm[i] = J[i]
        k = self.periods
        self.periods += 1
        self._belt(q7_m)
        if self.threshold_m_s > 0 and abs(v_ref_m_s) >= self.threshold_m_s:
            d = 1 if v_ref_m_s > 0 else -1
            if d != self._dir:
                if self._dir:
                    self.reversals += 1
                    if self._reversal_at >= 0:
                        gap = (k - self._reversal_at) * self.dt_s
                        self.reversal_gap_min_s = min(self.reversal_gap_min_s, gap)
                    self._reversal_at = k
                self._dir = d
        if self._last != self._last:  # (the first: from the reference it was given)
            self._last = q7_ref_m - v_ref_m_s * self.dt_s
        step = q7_ref_m - self._last
        self._last = q7_ref_m
        speed = step / self.dt_s
        accel = abs(speed - self._speed) / self.dt_s
        self._speed = speed
        self.travel_m += abs(step)
        self.speed_peak_m_s = max(self.speed_peak_m_s, abs(speed))
        self.accel_peak_m_s2 = max(self.accel_peak_m_s2, accel)

    def _belt(self, q7_m: float) -> None:
        x = self._measured
        x.append(q7_m)
        n = ACCEL_WINDOW
        if len(x) > 2 * n:
            del x[0]
            h = n * self.dt_s
            self.belt_accel_m_s2 = (x[-1] - 2.0 * x[-1 - n] + x[0]) / (h * h)
            self.belt_accel_peak_m_s2 = max(self.belt_accel_peak_m_s2, abs(self.belt_accel_m_s2))

    def summary(self) -> dict[str, object]:
        minutes = self.periods * self.dt_s / 60.0
        return {
            "worst_margin": None if self.worst_margin == -math.inf else round(self.worst_margin, 6),
            "travel_m": round(self.travel_m, 6),
            "reversals": self.reversals,
            "reversals_per_min": round(self.reversals / minutes, 3) if minutes > 0 else None,
            "reversal_gap_min_s": (
                None if self.reversal_gap_min_s == math.inf else round(self.reversal_gap_min_s, 4)
            ),
            "reversal_threshold_m_s": self.threshold_m_s,
            "speed_peak_m_s": round(self.speed_peak_m_s, 6),
            "accel_peak_m_s2": round(self.accel_peak_m_s2, 6),
            "belt_accel_peak_m_s2": round(self.belt_accel_peak_m_s2, 6),
        }


ACCEL_WINDOW = 7
"""Periods over which the belt's acceleration is taken (50 ms at 7.1 ms)."""


@dataclass
class CaseResult:
    """What one case did."""

    name: str
    completed: bool = False
    stopped_at_s: float | None = None
    # how it ended: completed, stopped (a stop of the method or the plant's), error,
    # interrupted (Ctrl-C), terminated (SIGTERM); and why, in words (None: completed)
    end_how: str = "running"
    end_reason: str | None = None
    duration_s: float = 0.0
    s_reached_m: float = 0.0
    path_length_m: float = 0.0
    q7_min_m: float = math.inf
    q7_max_m: float = -math.inf
    dry_periods: int = 0
    switch_periods: int = 0
    periods: int = 0
    max_step_ratio: float = 0.0
    tool_speed_min_m_s: float | None = None  # where the path bends (an acceleration limit)
    tool_speed_min_at_m: float | None = None  # the arc length of the envelope's lowest [m]
    tool_speed_min_cause: str | None = None  # bend (the path's) or joints (the arm's)
    # the reference shaping's figures (control.shaping.JointShaper): the periods it cut
    # the cycle's joint references in, its peak acceleration and speed over their limits
    shaping: dict[str, float] | None = None
    events: list[Event] = field(default_factory=list)
    dynamic: bool = False
    D_max_mm: float = 0.0
    D_sum_sq_mm2: float = 0.0
    D_robot_max_mm: float = 0.0  # from the real robot's own feedback (hardware runs)
    D_robot_sum_sq_mm2: float = 0.0
    robot_periods: int = 0
    captures: list = field(default_factory=list)  # twin.camera.capture.CaptureResult, in order
    # per part's contour: [part index, s start, s end, D max, sum of D^2, samples, the
    # same three from the robot's own feedback, and its twin.case.accuracy.ContourAccuracy
    # or None]
    contours: list[list] = field(default_factory=list)
    q7: Q7Figures | None = None  # how q7's reference moved (set by the case loop)
    guard_periods: int = 0  # the planned case: the periods its guard (the relay) drove
    plan_times_s: list[float] = field(default_factory=list)  # each plan's making [s]
    # in real time: the periods whose upkeep waited for the time (twin.case.upkeep)
    upkeep: dict | None = None

    def q7_figures(self) -> dict[str, object]:
        """The q7 figures of summary.json: its reference's travel, reversals, peak speed
        and acceleration, the worst margin; the periods the relay drove (the system's
        switch on; the planned case's guard) and the plans' making times."""
        out: dict[str, object] = dict(self.q7.summary()) if self.q7 is not None else {}
        out["relay_periods"] = self.guard_periods if self.name == "planned" else self.switch_periods
        if self.plan_times_s:
            times = sorted(self.plan_times_s)
            out["plans"] = len(times)
            out["plan_time_ms"] = {
                "median": round(1e3 * times[len(times) // 2], 3),
                "max": round(1e3 * times[-1], 3),
            }
        return out

    def contour_at(self, s_m: float) -> list | None:
        """The entry of :attr:`contours` whose stretch the arc length s_m is on."""
        for st in self.contours:
            if st[1] <= s_m <= st[2]:
                return st
        return None

    def add_deviation(self, D_mm: float, contour: list | None) -> None:
        """One period's D [mm], on the whole path and on ``contour`` (an entry of
        :attr:`contours`, or None off the contours)."""
        self.D_max_mm = max(self.D_max_mm, D_mm)
        self.D_sum_sq_mm2 += D_mm * D_mm
        if contour is not None:
            contour[3] = max(contour[3], D_mm)
            contour[4] += D_mm * D_mm
            contour[5] += 1

    @property
    def capture(self):
        """The first capture (None without a camera)."""
        return self.captures[0] if self.captures else None

    def add_robot_deviation(self, D_mm: float, contour: list | None) -> None:
        """One period's D [mm] from the real robot's feedback (see :meth:`add_deviation`)."""
        self.D_robot_max_mm = max(self.D_robot_max_mm, D_mm)
        self.D_robot_sum_sq_mm2 += D_mm * D_mm
        self.robot_periods += 1
        if contour is not None:
            contour[6] = max(contour[6], D_mm)
            contour[7] += D_mm * D_mm
            contour[8] += 1

    def robot_figures(self) -> dict[str, object]:
        """D from the real robot's own feedback [mm], over the path and on the contours
        (None where there was no robot)."""
        n = self.robot_periods
        if n == 0:
            return {
                k: None
                for k in (
                    "D_robot_max_mm",
                    "D_robot_rms_mm",
                    "D_robot_contour_max_mm",
                    "D_robot_contour_rms_mm",
                )
            }
        nc = sum(c[8] for c in self.contours)
        sq = sum(c[7] for c in self.contours)
        return {
            "D_robot_max_mm": round(self.D_robot_max_mm, 6),
            "D_robot_rms_mm": round(math.sqrt(self.D_robot_sum_sq_mm2 / n), 6),
            "D_robot_contour_max_mm": (round(max(c[6] for c in self.contours), 6) if nc else None),
            "D_robot_contour_rms_mm": round(math.sqrt(sq / nc), 6) if nc else None,
        }

    def contour_figures(self) -> dict[str, object]:
        """D over the stretches where the tool is on a part's contour [mm]: all of them,
        and each part's (None without a contour, or where it was never reached)."""
        per_part = []
        n_all, sq_all, mx_all = 0, 0.0, 0.0
        d_part: list[float] = []
        for index, s0, s1, mx, sq, n, _rmx, _rsq, _rn, acc in self.contours:
            entry = {
                "part": index + 1,
                "s_m": [round(s0, 6), round(s1, 6)],
                "samples": n,
                "D_contour_max_mm": round(mx, 6) if n else None,
                "D_contour_rms_mm": round(math.sqrt(sq / n), 6) if n else None,
            }
            if acc is not None:
                entry.update(acc.figures(mx if n else None))
                d_part += acc.D_part_mm
            per_part.append(entry)
            n_all, sq_all, mx_all = n_all + n, sq_all + sq, max(mx_all, mx)
        return {
            "D_contour_max_mm": round(mx_all, 6) if n_all else None,
            "D_contour_rms_mm": round(math.sqrt(sq_all / n_all), 6) if n_all else None,
            # the tool against the parts' true outlines, all parts (twin runs)
            "D_part_max_mm": round(max(d_part), 4) if d_part else None,
            "D_part_rms_mm": (
                round(math.sqrt(sum(x * x for x in d_part) / len(d_part)), 4) if d_part else None
            ),
            "D_part_p95_mm": round(float(percentile(d_part, 95.0)), 4) if d_part else None,
            "contours": per_part,
        }

    def take_shaping(self, shaper) -> None:
        """The plant's shaper's figures as the path's (before the stop that ends it)."""
        if shaper is None:
            return
        self.shaping = {
            "limited_periods": shaper.limited,
            "peak_accel_ratio": round(shaper.peak_accel_ratio, 6),
            "peak_speed_ratio": round(shaper.peak_speed_ratio, 6),
        }

    def indicator_figures(self) -> dict[str, float | None]:
        """Each indicator's largest over the case (J3's: 1 - |q5| / pi at q5's nearest
        to 0; null before the first period)."""
        jm = self.q7.J_max if self.q7 is not None else [-math.inf] * 4
        return {f"J{i + 1}": None if v == -math.inf else round(v, 6) for i, v in enumerate(jm)}

    def end_on_contour(self) -> int | None:
        """The part (1-based) on whose contour a stopped case ended; None otherwise."""
        if self.completed or self.end_how == "running":
            return None
        st = self.contour_at(self.s_reached_m)
        return None if st is None else st[0] + 1

    def summary(self) -> dict[str, object]:
        by_kind: dict[str, list[float]] = {}
        for e in self.events:
            by_kind.setdefault(e.kind, []).append(round(e.time_s, 6))
        return {
            "completed": self.completed,
            "stopped_at_s": self.stopped_at_s,
            "end": {
                "how": self.end_how,
                "reason": self.end_reason,
                "at_s": round(self.duration_s, 6),
                "on_contour": self.end_on_contour(),
            },
            "duration_s": round(self.duration_s, 6),
            "periods": self.periods,
            "path_length_m": round(self.path_length_m, 6),
            "s_reached_m": round(self.s_reached_m, 6),
            # (null before the first period: a case that ended on its way to the start)
            "q7_range_m": (
                [round(self.q7_min_m, 6), round(self.q7_max_m, 6)] if self.periods else None
            ),
            "q7_moving_periods": self.switch_periods,
            "q7": self.q7_figures(),
            "dry_periods": self.dry_periods,
            "max_joint_step_over_speed_limit": round(self.max_step_ratio, 6),
            # the program device's slowest, round the path's tightest bend (null: the
            # constant speed, no acceleration limit)
            "tool_speed_min_m_s": (
                None if self.tool_speed_min_m_s is None else round(self.tool_speed_min_m_s, 6)
            ),
            # where along the path its envelope is lowest, and what sets it there: the
            # path's bend, or the arm's joints (their speed or acceleration)
            "tool_speed_min_at_m": (
                None if self.tool_speed_min_at_m is None else round(self.tool_speed_min_at_m, 6)
            ),
            "tool_speed_min_cause": self.tool_speed_min_cause,
            # the periods the shaping cut the cycle's joint references in, in every mode:
            # what the robot is sent, the twin alone is sent too
            "shaping": self.shaping,
            # real time only: the periods whose path upkeep waited (null in simulated time)
            "upkeep": self.upkeep,
            "indicators_max": self.indicator_figures(),
            "events": [e.as_dict() for e in self.events],
            "events_by_kind": by_kind,
            # the events no plan_predicts told at least 0.5 s before (a planned case's;
            # the relay's foresees nothing: all of its events)
            "events_unforeseen": [e.as_dict() for e in unannounced(self.events)],
            "dynamic": self.dynamic,
            "D_max_mm": round(self.D_max_mm, 6),
            "D_rms_mm": round(math.sqrt(self.D_sum_sq_mm2 / max(self.periods, 1)), 6),
            **self.contour_figures(),
            **self.robot_figures(),
            "capture": self.capture.summary() if self.capture is not None else None,
            "captures": [c.summary() for c in self.captures],
        }
