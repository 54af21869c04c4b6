"""The relay q7 controller (SPEC section 5, blocks C, 2 and 1 of the paper's Figure 5)."""

from __future__ import annotations

import math
from typing import NamedTuple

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
        self._on = False

    def reset(self) -> None:
        self._on = False

    def decide(self, margin: float, margin_plus: float) -> RelayDecision:
        """One period: ``margin`` at the measured q7, ``margin_plus`` at q7 + dq7."""
        if self._on:
            self._on = margin > -self.deadband
        else:
            self._on = margin > 0.0
        if not self._on:
            return RelayDecision(False, 0.0, margin, margin_plus)
        v = self.v7_m_s if margin_plus < margin else -self.v7_m_s
        return RelayDecision(True, v, margin, margin_plus)
