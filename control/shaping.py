"""Reference shaping: the joint references of the control cycle made into commands a
robot may be sent, period by period: inside the joint limits (a reference past a limit is
held at it, revolute ones taken the short way round, so the IK's wrap at +-pi never
becomes a move the long way round), no joint faster than its speed, none accelerating
harder than its speed over ``accel_time_s``, and braking in time for a limit. A reference
that keeps within all of these comes through unchanged.

:meth:`JointShaper.stop_step` brings the joints to rest within the same acceleration,
all at once along the direction they were moving (the decelerating stop every hardware
run ends with).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from control import shaping_core as sc
from control.errors import InputError

__all__ = ["JointShaper"]


class JointShaper:
    """Shapes the references of n revolute joints.

    Args:
        lower, upper: Joint limits [rad].
        qd_max: Joint speeds [rad/s].
        accel_time_s: Time to reach full speed from rest [s]; the acceleration limit is
            ``qd_max / accel_time_s``.
        dt_s: The period [s].
        margin_rad: Commands stay this far inside the limits [rad] (a robot sent exactly
            to a limit that is also its controller's range edge alarms on rounding).

    Attributes:
        q: The last command [rad]. v: Its speed [rad/s].
        peak_accel_ratio: The largest acceleration commanded, over its limit (<= 1).
        peak_speed_ratio: The largest speed commanded, over its limit (<= 1).
        limited: Periods in which the command differed from the reference.
    """

    def __init__(
        self,
        lower: Sequence[float],
        upper: Sequence[float],
        qd_max: Sequence[float],
        accel_time_s: float,
        dt_s: float,
        margin_rad: float = 0.0,
    ) -> None:
        n = len(qd_max)
        if not (len(lower) == len(upper) == n) or n == 0:
            raise InputError("lower, upper, qd_max", "expected the same number of joints")
        if accel_time_s <= 0 or dt_s <= 0 or any(v <= 0 for v in qd_max):
            raise InputError("accel_time_s, dt_s, qd_max", "expected positive values")
        if margin_rad < 0 or any(
            b - a <= 2 * margin_rad for a, b in zip(lower, upper, strict=True)
        ):
            raise InputError("margin_rad", "expected a margin smaller than half of every range")
        self.dt = dt_s
        S = np.zeros((sc.S_ROWS, n))
        S[sc.S_LO] = [v + margin_rad for v in lower]
        S[sc.S_HI] = [v - margin_rad for v in upper]
        S[sc.S_VMAX] = qd_max
        S[sc.S_AMAX] = [v / accel_time_s for v in qd_max]
        S[sc.S_Q] = 0.5 * (S[sc.S_LO] + S[sc.S_HI])
        S[sc.S_TARGET] = S[sc.S_Q]
        self._S = S  # (control.shaping_core's rows: the limits, the command, its speed)
        self._P = np.zeros(2)  # the peaks, accel and speed, over their limits
        self.limited = 0

    lo = property(lambda self: self._S[sc.S_LO].tolist())
    hi = property(lambda self: self._S[sc.S_HI].tolist())
    v_max = property(lambda self: self._S[sc.S_VMAX].tolist())
    a_max = property(lambda self: self._S[sc.S_AMAX].tolist())
    q = property(lambda self: self._S[sc.S_Q].tolist())
    v = property(lambda self: self._S[sc.S_V].tolist())

    @property
    def peak_accel_ratio(self) -> float:
        return float(self._P[sc.P_ACCEL])

    @peak_accel_ratio.setter
    def peak_accel_ratio(self, value: float) -> None:
        self._P[sc.P_ACCEL] = value

    @property
    def peak_speed_ratio(self) -> float:
        return float(self._P[sc.P_SPEED])

    @peak_speed_ratio.setter
    def peak_speed_ratio(self, value: float) -> None:
        self._P[sc.P_SPEED] = value

    def reset(self, q: Sequence[float]) -> None:
        """At rest at q [rad] (clamped into the limits)."""
        S = self._S
        S[sc.S_Q] = [min(max(v, a), b) for v, a, b in zip(q, self.lo, self.hi, strict=True)]
        S[sc.S_V] = 0.0
        S[sc.S_TARGET] = S[sc.S_Q]

    @property
    def at_rest(self) -> bool:
        return not self._S[sc.S_V].any()

    def step(self, q_ref: Sequence[float]) -> list[float]:
        """One period's command for the references q_ref [rad]: each the short way round
        from where the command is, held at a limit, caught up with as fast as it can
        stop, within the speed, slowed in time for the limits, and within the
        acceleration (checked last: never exceeded); :mod:`control.shaping_core`."""
        ref = np.asarray(q_ref, dtype=np.float64)
        if ref.shape != (self._S.shape[1],):
            raise InputError("q_ref", f"expected {self._S.shape[1]} joint references")
        self.limited += sc.shape_step(self._S, self._P, ref, self.dt)
        return self._S[sc.S_Q].tolist()

    def stop_step(self) -> list[float]:
        """One period of the decelerating stop: every joint slows at a common rate, so
        that all come to rest together (on the line they were moving along)."""
        sc.stop_step(self._S, self._P, self.dt)
        return self._S[sc.S_Q].tolist()
