"""A real-time case's upkeep done when its period has the time for it: the speed
envelope of the path's new samples and the arm's cap ahead (what
:meth:`control.period.ControlPeriod.upkeep_due` names), and a finished picture's join to
the path (its attach, the part's accuracy, its record: :meth:`UpkeepBudget.allows`) cost
milliseconds on a slow machine, on top of the period's own computing; where the period
has not that much to spare, they wait a period, at most
:data:`control.period.UPKEEP_WAIT_MAX` in a row.

What each costs is learnt as the run goes (the CPU time of the periods that did it, the
largest of the recent ones), so the rule fits the machine it runs on."""

from __future__ import annotations

import time
from collections.abc import Callable

from control.period import UPKEEP_WAIT_MAX, ControlPeriod

__all__ = ["UpkeepBudget"]

_FIRST_COST_S = {"path": 0.002, "arm": 0.001, "join": 0.002}
"""What each is expected to cost before it has run once [s] (a first upkeep in a period
already full would overrun it: the cost is learnt only once it has run)."""
_FORGET = 0.9  # each time an upkeep is done, the cost it is expected to take decays so far


class UpkeepBudget:
    """The period's upkeep when ``spare()`` (the plant's :meth:`spare_s`) covers what it
    costs.

    Attributes:
        cost_s: What each kind of upkeep is expected to cost [s of CPU time].
        waits: Periods whose upkeep waited.
        forced: Upkeeps done after the most periods of waiting, with or without the time.
    """

    def __init__(self, spare: Callable[[], float]) -> None:
        self.spare = spare
        self.cost_s = dict(_FIRST_COST_S)
        self.waits = 0
        self.forced = 0
        self._waited: dict[str, int] = {}  # (allows' kinds: the periods they waited)

    def step(self, period: ControlPeriod, t_s: float, q7_m: float, q7_ref_m: float) -> int:
        """:meth:`ControlPeriod.step`, its upkeep allowed if the period has the time."""
        due = period.upkeep_due(q7_m)
        if due is None:
            return period.step(t_s, q7_m, q7_ref_m)
        allowed = self.spare() >= self.cost_s[due]
        waited = period.waited
        t0 = time.thread_time()
        bits = period.step(t_s, q7_m, q7_ref_m, upkeep=allowed)
        if period.waited:
            self.waits += 1
            return bits
        self.forced += not allowed and waited > 0
        cost = time.thread_time() - t0
        self.cost_s[due] = max(cost, _FORGET * self.cost_s[due])
        return bits

    def allows(self, kind: str) -> bool:
        """Whether the upkeep ``kind`` (one that is not the control period's) may run in
        this period: it has its learnt cost to spare, or the upkeep has waited
        :data:`UPKEEP_WAIT_MAX` periods (a wait counted here; :meth:`done` ends it)."""
        waited = self._waited.get(kind, 0)
        if self.spare() >= self.cost_s.get(kind, 0.0):
            return True
        if waited >= UPKEEP_WAIT_MAX:
            self.forced += 1
            return True
        self._waited[kind] = waited + 1
        self.waits += 1
        return False

    def done(self, kind: str, cost_s: float) -> None:
        """The upkeep ``kind`` ran, taking ``cost_s`` of CPU time: learnt, its wait over."""
        self._waited[kind] = 0
        self.cost_s[kind] = max(cost_s, _FORGET * self.cost_s.get(kind, 0.0))

    def summary(self) -> dict[str, object]:
        """For summary.json: the periods that waited, the upkeeps forced, the costs."""
        return {
            "waited_periods": self.waits,
            "forced": self.forced,
            "cost_ms": {k: round(v * 1e3, 3) for k, v in self.cost_s.items()},
        }
