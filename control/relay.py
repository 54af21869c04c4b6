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

    Args:
        v7_m_s: Constant q7 speed while the switch is on [m/s].
        deadband: Hysteresis on the switch: once on it stays on until m < -deadband
            (0 is the paper's plain switch). Reported with every run.
    """

    def __init__(self, v7_m_s: float, deadband: float = 0.0) -> None:
        if not v7_m_s > 0 or not math.isfinite(v7_m_s):
            raise InputError("v7_m_s", f"expected a positive speed, got {v7_m_s}")
        if not deadband >= 0:
            raise InputError("deadband", f"expected a non-negative value, got {deadband}")
        self.v7_m_s = v7_m_s
        self.deadband = deadband
        self.state = np.zeros(1)
        """The switch, 1.0 while on (the compiled core's, :func:`control.core.relay_decide`)."""

    def reset(self) -> None:
        self.state[0] = 0.0

    def decide(self, margin: float, margin_plus: float) -> RelayDecision:
        """One period: ``margin`` at the measured q7, ``margin_plus`` at q7 + dq7."""
        v = core.relay_decide(self.state, self.v7_m_s, self.deadband, margin, margin_plus)
        return RelayDecision(bool(self.state[0]), v, margin, margin_plus)
