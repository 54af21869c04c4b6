"""The relay q7 controller (SPEC section 5, blocks C, 2 and 1 of the paper's Figure 5)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from control import core
from control.errors import InputError

__all__ = ["Relay", "RelayDecision"]


class RelayDecision(NamedTuple):
    """What the relay decided in one period.

    Attributes:
        switch_on: Switch 2: the q7 drive is connected.
        velocity_m_s: q7 velocity reference, +v7, -v7 or 0 [m/s].
        margin: m = max_i (J_i - J_ith) at the measured q7.
        margin_plus: m+ at q7 + dq7 (inf where the IK has no solution there).
    """

    switch_on: bool
    velocity_m_s: float
    margin: float
    margin_plus: float


class Relay:
    """Switch and relay: on while m > 0, moving q7 in the direction that lowers m.

    The paper's relay (SPEC section 5) gives +-v7 every period, and where m has its
    minimum along q7 it reverses q7 every few periods (the belt dithers about it): a gear
    motor wants seconds between reversals. The settings below (SPEC section 5 allows
    them, each reported) make it a drive a motor can live with; all 0 is the paper's.

    Args:
        v7_m_s: Constant q7 speed while the switch is on [m/s].
        deadband: Hysteresis on the switch: once on it stays on until m < -deadband
            (0 is the paper's plain switch). Reported with every run.
        dt_s: The control period [s] (the dwell's and the acceleration's clock).
        dwell_s: The least time between two reversals [s]: a reversal asked sooner
            stops q7 (velocity 0) until the dwell has passed. 0: none.
        hysteresis: On the direction: q7 keeps the way it moves unless m+ - m says the
            other way by more than this. 0: none.
        accel_m_s2: The velocity reference's acceleration limit [m/s^2]. 0: none (a
            step to +-v7 in one period, the paper's).
        slope_full: The slope |m+ - m| (per dq7) at which q7 moves at v7; where the
            slope is flatter the speed falls in proportion (it settles where m is
            lowest instead of dithering about it). 0: v7 whatever the slope.
        threshold_m_s: A velocity of at least this either way is a direction (a change
            of it a reversal) [m/s]; default 10 % of v7.
    """

    def __init__(
        self,
        v7_m_s: float,
        deadband: float = 0.0,
        *,
        dt_s: float = 0.0,
        dwell_s: float = 0.0,
        hysteresis: float = 0.0,
        accel_m_s2: float = 0.0,
        slope_full: float = 0.0,
        threshold_m_s: float | None = None,
    ) -> None:
        if not v7_m_s > 0 or not math.isfinite(v7_m_s):
            raise InputError("v7_m_s", f"expected a positive speed, got {v7_m_s}")
        for name, value in (
            ("deadband", deadband),
            ("dwell_s", dwell_s),
            ("hysteresis", hysteresis),
            ("accel_m_s2", accel_m_s2),
            ("slope_full", slope_full),
        ):
            if not (value >= 0 and math.isfinite(value)):
                raise InputError(name, f"expected a non-negative number, got {value}")
        if (dwell_s > 0 or accel_m_s2 > 0) and not dt_s > 0:
            raise InputError("dt_s", f"a dwell or an acceleration needs the period, got {dt_s}")
        threshold = 0.1 * v7_m_s if threshold_m_s is None else threshold_m_s
        if not 0 < threshold <= v7_m_s:
            raise InputError("threshold_m_s", f"expected a speed in (0, v7], got {threshold}")
        self.v7_m_s = v7_m_s
        self.deadband = deadband
        self.dwell_s = dwell_s
        self.hysteresis = hysteresis
        self.accel_m_s2 = accel_m_s2
        self.slope_full = slope_full
        self.state = np.zeros(core.N_RELAY)
        """The compiled core's state and settings (:data:`control.core.N_RELAY`,; the
        switch is ``state[0]``, 1.0 while on; :func:`control.core.relay_decide`)."""
        st = self.state
        st[core.RS_HYST], st[core.RS_DWELL], st[core.RS_ACCEL] = hysteresis, dwell_s, accel_m_s2
        st[core.RS_SLOPE], st[core.RS_DT], st[core.RS_THRESHOLD] = slope_full, dt_s, threshold
        st[core.RS_SINCE] = math.inf  # (no reversal yet: the first may come at once)

    def reset(self) -> None:
        st = self.state
        st[core.RS_ON] = st[core.RS_V] = st[core.RS_DIR] = 0.0
        st[core.RS_REVERSALS] = st[core.RS_HELD] = 0.0
        st[core.RS_SINCE] = math.inf

    @property
    def reversals(self) -> int:
        """The reversals so far (a velocity of at least the threshold the other way)."""
        return int(self.state[core.RS_REVERSALS])

    @property
    def held_periods(self) -> int:
        """The periods a reversal was held back by the dwell."""
        return int(self.state[core.RS_HELD])

    def settings(self) -> dict[str, float]:
        """What a run reports of the relay (beside the switch's deadband)."""
        return {
            "deadband": self.deadband,
            "dwell_s": self.dwell_s,
            "hysteresis": self.hysteresis,
            "accel_m_s2": self.accel_m_s2,
            "slope_full": self.slope_full,
            "threshold_m_s": float(self.state[core.RS_THRESHOLD]),
        }

    def decide(self, margin: float, margin_plus: float) -> RelayDecision:
        """One period: ``margin`` at the measured q7, ``margin_plus`` at q7 + dq7."""
        v = core.relay_decide(self.state, self.v7_m_s, self.deadband, margin, margin_plus)
        return RelayDecision(bool(self.state[0] > 0.5), v, margin, margin_plus)
