"""A loop that holds its period on the monotonic clock and records every late cycle.

Each :meth:`PeriodClock.wait` sleeps to a little before the next deadline and spins the
rest (the OS's sleep overshoots by a fraction of a millisecond), so the periods stay
within a few tens of microseconds of the target. Deadlines advance by whole periods
from the start: a late cycle does not shift the ones after it; one later than a whole
period is a missed period and is counted as such.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

__all__ = ["PeriodClock"]

_SPIN_S = 0.0008  # the last stretch before a deadline is spun, not slept


@dataclass
class PeriodClock:
    """Holds ``period_s`` between the starts of the loop's cycles.

    Attributes:
        period_s: The period [s].
        late: (cycle, how late [s]) of every cycle that began after its deadline.
        missed: Cycles that began a whole period or more late.
    """

    period_s: float
    late: list[tuple[int, float]] = field(default_factory=list)
    missed: int = 0
    cycle: int = 0
    _deadline: float | None = None
    starts: list[float] = field(default_factory=list)

    def start(self) -> float:
        """Begin: the first cycle starts now."""
        now = time.monotonic()
        self._deadline = now
        self.cycle = 0
        self.starts = [now]
        return now

    def until_next(self) -> float:
        """Seconds from now to the next cycle's start (a period from now before start)."""
        if self._deadline is None:
            return self.period_s
        return self._deadline + self.period_s - time.monotonic()

    def wait(self) -> float:
        """Wait for the next cycle's start; returns how late it began [s] (0 on time)."""
        if self._deadline is None:
            return self.start() * 0.0
        self._deadline += self.period_s
        self.cycle += 1
        while True:
            left = self._deadline - time.monotonic()
            if left <= 0:
                break
            if left > _SPIN_S:
                time.sleep(left - _SPIN_S)
        now = time.monotonic()
        self.starts.append(now)
        lateness = now - self._deadline
        if lateness > 1e-4:
            self.late.append((self.cycle, lateness))
            if lateness >= self.period_s:
                self.missed += 1
                # start again from now: the periods after a stall keep their length
                self._deadline = now
        return max(lateness, 0.0)
