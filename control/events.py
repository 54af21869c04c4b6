"""Detection of the events a run reports (SPEC section 5, the paper's Figures 7a and 16).

- ``joint_limit``: a joint reference reaches its limit (within ``limit_tol``), or, for a
  joint with limits of +-pi, wraps from one limit to the other in one step;
- ``jump``: a joint reference steps further in one period than ``jump_factor`` times
  what its speed allows (a reversal or flip); consecutive jumping periods are one event;
- ``shoulder_singularity``: J2 reaches ``shoulder_J2`` (the wrist centre near z');
- ``wrist_singularity``: J3 reaches ``wrist_J3`` (q5 near 0);
- ``boundary``: the pose is out of reach at the measured q7; the emergency stop;
- ``safe_stop``: the plant ended the motion itself (in lockstep: the robot diverged from
  the twin, or its link was lost); the detail says why.

Each is reported once on entry; it can be reported again after the condition has ended.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from control.limits import JointLimits

__all__ = ["EVENT_KINDS", "Event", "EventDetector", "EventSettings"]

EVENT_KINDS = (
    "joint_limit",
    "jump",
    "shoulder_singularity",
    "wrist_singularity",
    "boundary",
    "safe_stop",
)


@dataclass(frozen=True)
class Event:
    """One event: its kind, time [s], joint (1..7) where it applies, and a detail line."""

    kind: str
    time_s: float
    joint: int | None = None
    detail: str = ""

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"kind": self.kind, "time_s": round(self.time_s, 6)}
        if self.joint is not None:
            out["joint"] = self.joint
        if self.detail:
            out["detail"] = self.detail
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
    """Feeds on one period's references at a time and returns the events that began.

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
    _prev: tuple[float, ...] | None = None
    _at_limit: list[bool] = field(default_factory=lambda: [False] * 7)
    _jumping: list[bool] = field(default_factory=lambda: [False] * 6)
    _in_shoulder: bool = False
    _in_wrist: bool = False

    def __post_init__(self) -> None:
        s, lim = self.settings, self.limits
        tol = s.limit_tol_rad
        # Per coordinate: the band edges that count as "at the limit", whether a step of
        # more than pi is a wrap at +-pi, and the largest step that is not a jump.
        self._near = tuple(
            (lo + tol, hi - tol) for lo, hi in zip(lim.lower, lim.upper, strict=True)
        )
        self._wraps = tuple(
            i < 6 and _wraps_at_pi(lo, hi)
            for i, (lo, hi) in enumerate(zip(lim.lower, lim.upper, strict=True))
        )
        self._allowed = tuple(s.jump_factor * v * self.dt_s for v in self.qd_max_rad_s)

    def update(
        self, t_s: float, q: Sequence[float], q7_m: float, J: Sequence[float]
    ) -> list[Event]:
        """Events that begin at time ``t_s`` given references q1..q6, q7 and J1..J4."""
        s = self.settings
        out: list[Event] = []
        values = (*q, q7_m)
        prev = self._prev
        at_limit, jumping_now = self._at_limit, self._jumping
        for i in range(7):
            v = values[i]
            lo, hi = self._near[i]
            at = v <= lo or v >= hi
            step = v - prev[i] if prev is not None else 0.0
            wrapped = self._wraps[i] and abs(step) > math.pi
            if (at and not at_limit[i]) or wrapped:
                how = "wraps from one limit to the other" if wrapped else "at its limit"
                out.append(Event("joint_limit", t_s, i + 1, f"q{i + 1} {how} ({v:+.4f})"))
            at_limit[i] = at
            if i < 6 and prev is not None:
                # A wrap from +pi to -pi is a jump too: the joint cannot pass its limit.
                jumping = abs(step) > self._allowed[i]
                if jumping and not jumping_now[i]:
                    detail = f"q{i + 1} steps {step:+.4f} rad in one period"
                    out.append(Event("jump", t_s, i + 1, detail))
                jumping_now[i] = jumping
        shoulder = J[1] >= s.shoulder_J2
        if shoulder and not self._in_shoulder:
            out.append(Event("shoulder_singularity", t_s, None, f"J2 = {J[1]:.4f}"))
        self._in_shoulder = shoulder
        wrist = J[2] >= s.wrist_J3
        if wrist and not self._in_wrist:
            out.append(Event("wrist_singularity", t_s, None, f"J3 = {J[2]:.4f}, q5 = {q[4]:+.4f}"))
        self._in_wrist = wrist
        self._prev = values
        return out

    @staticmethod
    def boundary(t_s: float, detail: str) -> Event:
        """The emergency stop at the workspace boundary."""
        return Event("boundary", t_s, None, detail)


def _wraps_at_pi(lo: float, hi: float) -> bool:
    return abs(lo + math.pi) < 1e-9 and abs(hi - math.pi) < 1e-9
