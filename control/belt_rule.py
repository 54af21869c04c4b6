"""The conveyor motor's rule, as the board's firmware keeps it (``follow_reference`` in
``hardware/conveyor_firmware/conveyor_firmware.ino``; the same steps, tick for tick).
The host's reference comes a step each period; the rule runs from the last point it had
to the new one over the period (and on at that speed until the next comes, a period at
most), and follows that line at its speed,
closing what is left no faster than braking at half ``a_max`` stops it; its speed at
most ``v_max``, changing at most ``a_max``, and never reversing within
``reversal_min_s`` of its last reversal (asked sooner, it stops and waits at rest). A
direction is a speed of at least ``reversal_speed``.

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

# the rule's state and settings (N_BELT,): the reference it gives [m] and its speed
# [m/s], its direction and the time since that began [s], the settings, the ticks it
# waited and cut, the ticks' clock [s], the host's line: from, to [m], its age and
# period [s]
B_CMD, B_V, B_DIR, B_SINCE, B_VMAX, B_AMAX, B_REV_S, B_REV_V, B_WAIT, B_CUT, B_CLOCK = range(11)
B_FROM, B_TO, B_AGE, B_PERIOD = 11, 12, 13, 14
N_BELT = 15
LINE_ON = 2.0
"""The line to the host's reference goes on past it for up to a period more (so many
periods in all) at its speed: the host's next reference, late by a tick against the
rule's 1 ms clock, finds the belt where a steady host would have it, not stopped."""


@njit(void(f8[::1], f8, f8), cache=True)
def belt_follow(st, ref_m, period_s) -> None:  # pragma: no cover (compiled)
    """A new reference ``ref_m`` [m] from the host, and the rule's ticks over its
    period ``period_s`` [s] (the ticks' own clock carries a tick's fraction over)."""
    dt = BELT_TICK_S
    # the line's point now (the last tick was the clock's leftover ago), and the new
    # line's age at the ticks to come
    now = st[B_AGE] + st[B_CLOCK]
    f = min(LINE_ON, now / st[B_PERIOD]) if st[B_PERIOD] > 0.0 else 1.0
    st[B_FROM] = st[B_FROM] + (st[B_TO] - st[B_FROM]) * f
    st[B_TO], st[B_AGE], st[B_PERIOD] = ref_m, -st[B_CLOCK], period_s
    st[B_CLOCK] += period_s
    while st[B_CLOCK] >= dt * (1.0 - 1e-9):
        st[B_CLOCK] -= dt
        st[B_AGE] += dt
        f = st[B_AGE] / period_s  # (past 1: the line goes on, a period at most)
        line_v = (st[B_TO] - st[B_FROM]) / period_s if f < LINE_ON else 0.0
        e = st[B_FROM] + (st[B_TO] - st[B_FROM]) * min(f, LINE_ON) - st[B_CMD]
        close = min(math.sqrt(st[B_AMAX] * abs(e)), abs(e) / dt)  # (braking at half)
        want = line_v + close if e >= 0.0 else line_v - close
        want = min(max(want, -st[B_VMAX]), st[B_VMAX])
        st[B_SINCE] += dt
        if st[B_DIR] != 0.0 and want * st[B_DIR] < 0.0 and st[B_SINCE] < st[B_REV_S]:
            want = 0.0  # too soon to reverse: stop and wait
            st[B_WAIT] += 1.0
        dv = st[B_AMAX] * dt
        v = min(max(want, st[B_V] - dv), st[B_V] + dv)
        if abs(v - want) > st[B_AMAX] * (period_s + 2.0 * dt):  # (beyond a period's)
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
        st[B_FROM] = st[B_TO] = q7_m
        st[B_AGE], st[B_PERIOD] = 1.0, 0.0

    def follow(self, ref_m: float, period_s: float) -> tuple[float, float]:
        """The reference [m] and its speed [m/s] a host's period ``period_s`` [s] after
        it sent ``ref_m``."""
        belt_follow(self.state, ref_m, period_s)
        return float(self.state[B_CMD]), float(self.state[B_V])

    @property
    def wait_ticks(self) -> int:
        """The ticks a reversal was held back (the board's ``reversal wait`` flag)."""
        return int(self.state[B_WAIT])

    @property
    def cut_ticks(self) -> int:
        """The ticks the acceleration limit cut a change of speed (``acceleration limit``)."""
        return int(self.state[B_CUT])
