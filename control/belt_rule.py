"""The conveyor motor's rule, as the board's firmware keeps it (``follow_reference`` in
``hardware/conveyor_firmware/conveyor_firmware.ino``; the same steps, tick for tick):
the belt's reference goes to the host's at most ``v_max``, changes speed at most
``a_max`` (braking so as to stop on the host's reference, not past it), and never
reverses within ``reversal_min_s`` of its last reversal (asked sooner, it stops and
waits at rest). A direction is a speed of at least ``reversal_speed``.

The twin's belt follows its reference through this rule (:class:`BeltRule`), so the twin
alone moves its belt as the board moves the real one, whatever the host asks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64 as f8
from numba import njit, void

from control.errors import InputError

__all__ = ["BELT_TICK_S", "BeltRule"]

BELT_TICK_S = 0.001
"""The firmware's control tick [s] (Timer2's 1 kHz)."""

# the rule's state and settings (N_BELT,)
B_CMD, B_V, B_DIR, B_SINCE, B_VMAX, B_AMAX, B_REV_S, B_REV_V, B_WAIT, B_CUT, B_CLOCK = range(11)
N_BELT = 11


@njit(void(f8[::1], f8, f8), cache=True)
def belt_follow(st, ref_m, duration_s) -> None:  # pragma: no cover (compiled)
    """The rule's ticks within ``duration_s`` [s] towards ``ref_m`` [m] (the ticks' own
    clock carries the fraction of a tick over to the next call)."""
    dt = BELT_TICK_S
    st[B_CLOCK] += duration_s
    while st[B_CLOCK] >= dt * (1.0 - 1e-9):
        st[B_CLOCK] -= dt
        e = ref_m - st[B_CMD]
        speed = min(math.sqrt(2.0 * st[B_AMAX] * abs(e)), abs(e) / dt, st[B_VMAX])
        want = speed if e >= 0.0 else -speed
        st[B_SINCE] += dt
        if st[B_DIR] != 0.0 and want * st[B_DIR] < 0.0 and st[B_SINCE] < st[B_REV_S]:
            want = 0.0  # too soon to reverse: stop and wait
            st[B_WAIT] += 1.0
        dv = st[B_AMAX] * dt
        v = min(max(want, st[B_V] - dv), st[B_V] + dv)
        if abs(v - want) > 2.0 * dv:
            st[B_CUT] += 1.0
        st[B_V] = v
        st[B_CMD] += v * dt
        if abs(v) >= st[B_REV_V]:
            d = 1.0 if v > 0.0 else -1.0
            if d != st[B_DIR]:
                st[B_DIR] = d
                st[B_SINCE] = 0.0


class BeltRule:
    """The belt's reference through the motor's rule.

    Args:
        v_max_m_s: The reference's largest speed [m/s] (the firmware's REF_SPEED).
        a_max_m_s2: Its largest acceleration [m/s^2].
        reversal_min_s: The least time between two reversals [s].
        reversal_speed_m_s: The speed that counts as a direction [m/s].
    """

    def __init__(
        self,
        v_max_m_s: float,
        a_max_m_s2: float,
        reversal_min_s: float,
        reversal_speed_m_s: float,
    ) -> None:
        for name, value in (
            ("v_max_m_s", v_max_m_s),
            ("a_max_m_s2", a_max_m_s2),
            ("reversal_speed_m_s", reversal_speed_m_s),
        ):
            if not (value > 0 and math.isfinite(value)):
                raise InputError(name, f"expected a positive number, got {value}")
        if not reversal_min_s >= 0:
            raise InputError("reversal_min_s", f"expected a time >= 0, got {reversal_min_s}")
        self.state = np.zeros(N_BELT)
        st = self.state
        st[B_VMAX], st[B_AMAX] = v_max_m_s, a_max_m_s2
        st[B_REV_S], st[B_REV_V] = reversal_min_s, reversal_speed_m_s

    def start(self, q7_m: float) -> None:
        """At rest at ``q7_m`` (the board's enable: its reference where the belt is)."""
        st = self.state
        st[B_CMD], st[B_V] = q7_m, 0.0

    def follow(self, ref_m: float, duration_s: float) -> tuple[float, float]:
        """The reference [m] and its speed [m/s] after ``duration_s`` towards ``ref_m``."""
        belt_follow(self.state, ref_m, duration_s)
        return float(self.state[B_CMD]), float(self.state[B_V])

    @property
    def wait_ticks(self) -> int:
        """The ticks a reversal was held back (the board's ``reversal wait`` flag)."""
        return int(self.state[B_WAIT])

    @property
    def cut_ticks(self) -> int:
        """The ticks the acceleration limit cut a change of speed (``acceleration limit``)."""
        return int(self.state[B_CUT])
