"""A loop that holds its period on the monotonic clock and records every late cycle.

Each :meth:`PeriodClock.wait` sleeps to a little before the next deadline and spins the
rest (the OS's sleep overshoots by a fraction of a millisecond), so the periods stay
within a few tens of microseconds of the target. Deadlines advance by whole periods
from the start: a late cycle does not shift the ones after it; one later than a whole
period is a missed period and is counted as such, and the ticks it went past are
skipped (the next cycle begins on the next tick of the same grid: a device that fitted
its own cycle to the loop's phase keeps it).

A late cycle has one of two causes, and the clock tells them apart: the loop's own
computing (the previous cycle's work, in the thread's CPU time, filled the period:
:attr:`PeriodClock.overruns`), or the machine (the work was done in time, and the thread
was not running when it should have been: preempted, or its virtual CPU descheduled by a
hypervisor, which no scheduling inside the machine prevents).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

__all__ = ["SPIN_S", "WORK_BIN_S", "PeriodClock"]

SPIN_S = 0.0008
"""The last stretch before a deadline, spun, not slept [s]."""
WORK_BIN_S = 1e-5
"""Width of the bins of the work's CPU time [s]."""
_WORK_BINS = 5000  # to 50 ms


@dataclass
class PeriodClock:
    """Holds ``period_s`` between the starts of the loop's cycles.

    Attributes:
        period_s: The period [s].
        late: (cycle, how late [s]) of every cycle that began after its deadline.
        missed: Cycles that began a whole period or more late.
        overruns: (cycle, the work's CPU time [s]) of the late cycles whose previous
            cycle's work took more CPU time than the period leaves (the loop's own fault).
        work_cpu_hist: How many cycles' work took each CPU time (from a cycle's start
            to the next wait), in bins of :data:`WORK_BIN_S` (the last: that or more): a
            run of hours keeps a few kilobytes.
        work_cpu_max_s: The most any cycle's work took [s].
    """

    period_s: float
    late: list[tuple[int, float]] = field(default_factory=list)
    missed: int = 0
    cycle: int = 0
    overruns: list[tuple[int, float]] = field(default_factory=list)
    work_cpu_hist: list[int] = field(default_factory=lambda: [0] * _WORK_BINS)
    work_cpu_max_s: float = 0.0
    _deadline: float | None = None
    _due: float | None = None
    _cpu_mark: float = 0.0
    starts: list[float] = field(default_factory=list)

    def start(self) -> float:
        """Begin: the first cycle starts now."""
        now = time.monotonic()
        self._deadline = self._due = now
        self.cycle = 0
        self.starts = [now]
        self._cpu_mark = time.thread_time()
        return now

    @property
    def tick(self) -> float | None:
        """When the current cycle should have begun [s, monotonic] (None before start;
        after a missed period, the tick it began late for, not the one it skipped to)."""
        return self._due

    def overran(self, cycle: int) -> bool:
        """Whether ``cycle`` began late through the loop's own work."""
        return any(c == cycle for c, _ in self.overruns[-4:])

    def work_figures_ms(self) -> dict[str, float]:
        """The work's CPU time per cycle: median, 99th percentile and largest [ms]."""
        n = sum(self.work_cpu_hist)

        def ms(q: float) -> float:  # the upper edge of the bin the quantile falls in
            seen = 0
            for i, count in enumerate(self.work_cpu_hist):
                seen += count
                if n and seen >= q * n:
                    return round(min((i + 1) * WORK_BIN_S, self.work_cpu_max_s) * 1e3, 3)
            return 0.0

        return {"median": ms(0.5), "p99": ms(0.99), "max": round(self.work_cpu_max_s * 1e3, 3)}

    def until_next(self) -> float:
        """Seconds from now to the next cycle's start (a period from now before start)."""
        if self._deadline is None:
            return self.period_s
        return self._deadline + self.period_s - time.monotonic()

    def wait(self) -> float:
        """Wait for the next cycle's start; returns how late it began [s] (0 on time)."""
        if self._deadline is None:
            return self.start() * 0.0
        work_cpu = time.thread_time() - self._cpu_mark
        self.work_cpu_hist[min(int(work_cpu / WORK_BIN_S), _WORK_BINS - 1)] += 1
        self.work_cpu_max_s = max(self.work_cpu_max_s, work_cpu)
        self._deadline += self.period_s
        self._due = self._deadline
        self.cycle += 1
        while True:
            left = self._deadline - time.monotonic()
            if left <= 0:
                break
            if left > SPIN_S:
                time.sleep(left - SPIN_S)
        now = time.monotonic()
        self.starts.append(now)
        lateness = now - self._deadline
        self._cpu_mark = time.thread_time()
        if lateness > 1e-4:
            self.late.append((self.cycle, lateness))
            if work_cpu > self.period_s - SPIN_S:
                self.overruns.append((self.cycle, work_cpu))
            if lateness >= self.period_s:
                self.missed += 1
                # the ticks gone by are skipped; this cycle is the last one's
                skipped = math.floor(lateness / self.period_s)
                self._deadline += skipped * self.period_s
        return max(lateness, 0.0)
