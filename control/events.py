"""Detection of the events a run reports (SPEC section 5, the paper's Figures 7a and 16).

- ``joint_limit``: a joint reference reaches its limit (within ``limit_tol``), or, for a
  joint with limits of +-pi, wraps from one limit to the other in one step;
- ``jump``: a joint reference steps further in one period than ``jump_factor`` times
  what its speed allows (a reversal or flip); consecutive jumping periods are one event;
- ``shoulder_singularity``: J2 reaches ``shoulder_J2`` (the wrist centre near z');
- ``wrist_singularity``: J3 reaches ``wrist_J3`` (q5 near 0);
- ``boundary``: the pose is out of reach at the measured q7; the emergency stop;
- ``safe_stop``: the plant ended the motion itself (in lockstep: the robot diverged from
  the twin, or its link was lost); the detail says why;
- ``aborted``: the run itself failed (an error in the loop, a segment that could not be
  sampled, the camera's worker) or was stopped by a signal; the detail says what.

Each is reported once on entry; it can be reported again after the condition has ended.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from control import core
from control.limits import JointLimits

__all__ = ["EVENT_KINDS", "Event", "EventDetector", "EventSettings"]

EVENT_KINDS = (
    "joint_limit",
    "jump",
    "shoulder_singularity",
    "wrist_singularity",
    "boundary",
    "safe_stop",
    "aborted",
    "plan_predicts",
)


@dataclass(frozen=True)
class Event:
    """One event: its kind, time [s], joint (1..7) where it applies, a detail line, and
    for a foreseen one (``plan_predicts``) the time it is expected at [s] and the kind it
    will be."""

    kind: str
    time_s: float
    joint: int | None = None
    detail: str = ""
    at_s: float | None = None
    predicts: str | None = None

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"kind": self.kind, "time_s": round(self.time_s, 6)}
        if self.joint is not None:
            out["joint"] = self.joint
        if self.detail:
            out["detail"] = self.detail
        if self.at_s is not None:
            out["at_s"] = round(self.at_s, 6)
        if self.predicts is not None:
            out["predicts"] = self.predicts
        return out


@dataclass(frozen=True)
class EventSettings:
    """Thresholds of the event detector.

    Attributes:
        jump_factor: A step beyond this many times the joint's one-period travel is a jump.
        shoulder_J2: J2 at or above which the shoulder singularity is entered.
        wrist_J3: J3 at or above which the wrist singularity is entered.
        limit_tol_rad: Distance from a limit that counts as reaching it [rad or m].
    """

    jump_factor: float = 2.0
    shoulder_J2: float = 0.99
    wrist_J3: float = 0.99
    limit_tol_rad: float = 1e-3


@dataclass
class EventDetector:
    """Feeds on one period's references at a time and returns the events that began
    (:func:`control.core.events_step`).

    Args:
        limits: Limits of q1..q7.
        qd_max_rad_s: Largest speeds of q1..q6 [rad/s].
        dt_s: Control period [s].
        settings: Detector thresholds.
    """

    limits: JointLimits
    qd_max_rad_s: Sequence[float]
    dt_s: float
    settings: EventSettings = field(default_factory=EventSettings)

    def __post_init__(self) -> None:
        s, lim = self.settings, self.limits
        tol = s.limit_tol_rad
        # Per coordinate: the band edges that count as "at the limit", whether a step of
        # more than pi is a wrap at +-pi, and the largest step that is not a jump.
        ec = np.zeros((core.EC_J + 1, 7))
        ec[core.EC_LO] = [lo + tol for lo in lim.lower]
        ec[core.EC_HI] = [hi - tol for hi in lim.upper]
        ec[core.EC_WRAPS, :6] = [
            _wraps_at_pi(lo, hi) for lo, hi in zip(lim.lower[:6], lim.upper[:6], strict=True)
        ]
        ec[core.EC_ALLOWED] = [s.jump_factor * v * self.dt_s for v in self.qd_max_rad_s] + [
            math.inf
        ]
        ec[core.EC_INV_STEP, :6] = [1.0 / (v * self.dt_s) for v in self.qd_max_rad_s]
        ec[core.EC_J, :2] = s.shoulder_J2, s.wrist_J3
        self._ec = ec
        self._es = np.zeros((core.ES_FLAGS + 1, 7))

    @property
    def max_step_ratio(self) -> float:
        """The largest step of q1..q6 in one period so far over what its top speed
        allows in one period."""
        return float(self._es[core.ES_FLAGS, 3])

    def update(
        self, t_s: float, q: Sequence[float], q7_m: float, J: Sequence[float]
    ) -> list[Event]:
        """Events that begin at time ``t_s`` given references q1..q6, q7 and J1..J4."""
        values = np.array([*q, q7_m])
        began = core.events_step(self._ec, self._es, values, np.asarray(J, dtype=float))
        return self.events(began, t_s, values.tolist(), J) if began else []

    def kernel_data(self) -> tuple[np.ndarray, np.ndarray]:
        """The constants and state :func:`control.core.events_step` takes (the same arrays
        for the detector's life)."""
        return self._ec, self._es

    def events(
        self, began: int, t_s: float, values: Sequence[float], J: Sequence[float]
    ) -> list[Event]:
        """The events ``events_step``'s bits ``began`` name, at ``t_s``, of references
        ``values`` (q1..q6, q7) and ``J``."""
        q = values
        out: list[Event] = []
        for i in range(7):
            v = values[i]
            if began & (core.EV_WRAP << i):
                out.append(
                    Event(
                        "joint_limit",
                        t_s,
                        i + 1,
                        f"q{i + 1} wraps from one limit to the other ({v:+.4f})",
                    )
                )
            elif began & (core.EV_LIMIT << i):
                out.append(Event("joint_limit", t_s, i + 1, f"q{i + 1} at its limit ({v:+.4f})"))
            if began & (core.EV_JUMP << i):
                step = self._es[core.ES_STEP, i]
                out.append(
                    Event("jump", t_s, i + 1, f"q{i + 1} steps {step:+.4f} rad in one period")
                )
        if began & core.EV_SHOULDER:
            out.append(Event("shoulder_singularity", t_s, None, f"J2 = {J[1]:.4f}"))
        if began & core.EV_WRIST:
            out.append(Event("wrist_singularity", t_s, None, f"J3 = {J[2]:.4f}, q5 = {q[4]:+.4f}"))
        return out

    @staticmethod
    def boundary(t_s: float, detail: str) -> Event:
        """The emergency stop at the workspace boundary."""
        return Event("boundary", t_s, None, detail)


def _wraps_at_pi(lo: float, hi: float) -> bool:
    return abs(lo + math.pi) < 1e-9 and abs(hi - math.pi) < 1e-9
