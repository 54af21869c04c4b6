"""twin.case.upkeep.UpkeepBudget's gate for the real-time loop's occasional work beyond
the control period's (a finished picture's join to the path): it waits for a period with
its learnt cost to spare, at most control.period.UPKEEP_WAIT_MAX periods in a row, and
the case's segments after a held picture wait for it (twin.case.admitting)."""

from __future__ import annotations

import math

from control.period import UPKEEP_WAIT_MAX
from twin.case.admitting import _Admitting
from twin.case.upkeep import UpkeepBudget


def test_a_join_waits_for_the_time_it_costs_and_never_longer_than_the_bound():
    spare = [0.0]
    budget = UpkeepBudget(lambda: spare[0])
    budget.done("join", 0.003)  # learnt: 3 ms
    waits = 0
    while not budget.allows("join"):
        waits += 1
        assert waits <= UPKEEP_WAIT_MAX
    assert waits == UPKEEP_WAIT_MAX and budget.forced == 1
    budget.done("join", 0.001)  # the wait ends; the cost forgets slowly, not at once
    assert 0.0025 < budget.cost_s["join"] < 0.003
    spare[0] = 0.004
    assert budget.allows("join") and budget.forced == 1
    assert budget.summary()["cost_ms"]["join"] == round(budget.cost_s["join"] * 1e3, 3)


class _Case(_Admitting):
    """A case's admitting alone: its budget, its held pictures, one pending segment."""

    def __init__(self, spare: float) -> None:
        self.upkeep = UpkeepBudget(lambda: spare)
        self.upkeep.done("join", 0.002)
        self._held: list = []
        self.pending = ["a segment after the picture"]
        self._admit_from_s = -math.inf


def test_a_held_picture_joins_in_order_and_the_segments_after_it_wait():
    case = _Case(spare=0.0)
    joined = list(case._joinable(iter(["shot 1", "shot 2"])))
    assert joined == [] and case._held == ["shot 1", "shot 2"]
    case.admit(1.0)  # returns at once: nothing of a segment is looked at
    assert case.pending == ["a segment after the picture"]
    for _ in range(UPKEEP_WAIT_MAX - 1):
        assert list(case._joinable(iter(()))) == []
    assert list(case._joinable(iter(()))) == ["shot 1"]  # forced, one period's join
    for _ in range(UPKEEP_WAIT_MAX - 1):  # the next waits its own (the first: that one)
        assert list(case._joinable(iter(()))) == []
    assert list(case._joinable(iter(()))) == ["shot 2"] and not case._held
    quick = _Case(spare=math.inf)
    assert list(quick._joinable(iter(["shot"]))) == ["shot"]
