"""The joint shaper as it was in Python (control/shaping.py before its period was
compiled, control/shaping_core.py): the oracle the compiled one is held to, to the bit."""

from __future__ import annotations

import math
from collections.abc import Sequence

_TWO_PI = 2.0 * math.pi


class PythonShaper:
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
            raise ValueError("lower, upper, qd_max", "expected the same number of joints")
        if accel_time_s <= 0 or dt_s <= 0 or any(v <= 0 for v in qd_max):
            raise ValueError("accel_time_s, dt_s, qd_max", "expected positive values")
        if margin_rad < 0 or any(
            b - a <= 2 * margin_rad for a, b in zip(lower, upper, strict=True)
        ):
            raise ValueError("margin_rad", "expected a margin smaller than half of every range")
        self.lo = [v + margin_rad for v in lower]
        self.hi = [v - margin_rad for v in upper]
        self.v_max = list(qd_max)
        self.a_max = [v / accel_time_s for v in qd_max]
        self.dt = dt_s
        self.q = [0.5 * (a + b) for a, b in zip(self.lo, self.hi, strict=True)]
        self.v = [0.0] * n
        self._target = list(self.q)
        self.peak_accel_ratio = 0.0
        self.peak_speed_ratio = 0.0
        self.limited = 0

    def reset(self, q: Sequence[float]) -> None:
        """At rest at q [rad] (clamped into the limits)."""
        self.q = [min(max(v, a), b) for v, a, b in zip(q, self.lo, self.hi, strict=True)]
        self.v = [0.0] * len(self.q)
        self._target = list(self.q)

    @property
    def at_rest(self) -> bool:
        return all(v == 0.0 for v in self.v)

    def _stoppable(self, j: int, d: float) -> float:
        """The largest speed from which joint j can stop within distance d [rad],
        slowing by at most its limit each period. In units of a dt per period and
        a dt^2: from x (n = floor x) it travels (n + 1) x - n (n + 1) / 2 to rest."""
        a_dt = self.a_max[j] * self.dt
        D = max(d, 0.0) / (a_dt * self.dt)
        n = math.floor((math.sqrt(1.0 + 8.0 * D) - 1.0) / 2.0)
        return a_dt * min(n + 1.0, (D + 0.5 * n * (n + 1)) / (n + 1))

    def _move(self, j: int, v: float) -> None:
        """Joint j towards speed v for one period: within its speed, slowed in time for
        its limits, and within its acceleration (checked last: never exceeded)."""
        dt, a = self.dt, self.a_max[j]
        v = min(max(v, -self.v_max[j]), self.v_max[j])
        v = min(v, self._stoppable(j, self.hi[j] - self.q[j]))
        v = max(v, -self._stoppable(j, self.q[j] - self.lo[j]))
        v = min(max(v, self.v[j] - a * dt), self.v[j] + a * dt)
        q = min(max(self.q[j] + v * dt, self.lo[j]), self.hi[j])
        v = (q - self.q[j]) / dt  # as moved
        self.peak_accel_ratio = max(self.peak_accel_ratio, abs(v - self.v[j]) / (a * dt))
        self.peak_speed_ratio = max(self.peak_speed_ratio, abs(v) / self.v_max[j])
        self.v[j], self.q[j] = v, q

    def step(self, q_ref: Sequence[float]) -> list[float]:
        """One period's command for the references q_ref [rad]."""
        dt = self.dt
        changed = False
        for j, ref in enumerate(q_ref):
            # the reference the short way round from where the command is, held at a limit
            target = self.q[j] + math.remainder(ref - self.q[j], _TWO_PI)
            target = min(max(target, self.lo[j]), self.hi[j])
            v_ref = (target - self._target[j]) / dt
            lag = self._target[j] - self.q[j]  # how far behind the last target it was
            catch_up = math.copysign(min(self._stoppable(j, abs(lag)), abs(lag) / dt), lag)
            v = min(max(v_ref + catch_up, -self.v_max[j]), self.v_max[j])
            self._target[j] = target
            self._move(j, v)
            changed = changed or abs(math.remainder(ref - self.q[j], _TWO_PI)) > 1e-9
        self.limited += changed
        return list(self.q)

    def stop_step(self) -> list[float]:
        """One period of the decelerating stop: every joint slows at a common rate, so
        that all come to rest together (on the line they were moving along)."""
        dt = self.dt
        t_stop = max(abs(v) / a for v, a in zip(self.v, self.a_max, strict=True))
        for j, v in enumerate(self.v):
            self._move(j, 0.0 if t_stop <= dt else v * (1.0 - dt / t_stop))
        self._target = list(self.q)
        return list(self.q)
