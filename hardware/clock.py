"""A loop that holds its period on the monotonic clock and records every late cycle.

Each :meth:`PeriodClock.wait` sleeps to a little before the next deadline and spins the
rest (the OS's sleep overshoots by a fraction of a millisecond), so the periods stay
within a few tens of microseconds of the target. Deadlines advance by whole periods
from the start: a late cycle does not shift the ones after it; one later than a whole
period is a missed period and is counted as such, and the ticks it went past are
skipped (the next cycle begins on the next tick of the same grid: a device that fitted
its own cycle to the loop's phase keeps it).

A late cycle has one of three causes, and the clock tells them apart: the loop's own
computing (the previous cycle's work, in the thread's CPU time, filled the period:
:attr:`PeriodClock.overruns`); the machine running slow (the work filled the period in
CPU time, but the processor did less in each CPU second than it does: a virtual CPU
slowed by its host, which shows as no steal: :attr:`PeriodClock.slow`); or the machine
not running the thread (the work was done in time, and the thread was not running when
it should have been: preempted, or its virtual CPU descheduled by a hypervisor, which no
scheduling inside the machine prevents).

The processor's speed is the clock's own yardstick, taken in the same run: the spin
before each deadline is a fixed loop, and how many of its turns a CPU second holds
(the thread's CPU time, so neither a preemption nor a wait for the interpreter's lock
counts) against the median of the run's last few hundred spins is the machine's speed
then; the loop may also take a short probe of the same loop within its work
(:meth:`PeriodClock.probe`: a slowdown of a few milliseconds can fall between two
spins). A cycle whose work, scaled to the speed measured in it (the median of its
probes; without probes, the slower of the spins before and after it), would have fitted
the period was slowed by the machine; any other is the loop's own.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

__all__ = ["SPIN_S", "SPEED_SLOW", "WORK_BIN_S", "PeriodClock", "judge_overrun"]

SPIN_S = 0.0008
"""The last stretch before a deadline, spun, not slept [s]."""
WORK_BIN_S = 1e-5
"""Width of the bins of the work's CPU time [s]."""
_WORK_BINS = 5000  # to 50 ms
SPEED_SLOW = 0.5
"""A spin at less than this share of the run's median speed is a slow machine's (counted
in :attr:`PeriodClock.slow_spins`)."""
_SPEED_RING = 256  # the spins the median speed is taken over
_SPEED_EVERY = 32  # new spins between two medians
_SPIN_MIN_CPU_S = 2e-4  # a shorter spin (the sleep overshot) measures nothing
PROBE_TURNS = 150
"""The turns of a probe of the machine's speed within the work (about 20 us)."""


def judge_overrun(work_cpu_s: float, speed: float | None, budget_s: float) -> str:
    """Whose a cycle's work over ``budget_s`` of CPU time is: ``"slow"`` (the machine's)
    where the work, at the processor's usual speed (``speed``, its measured share of it;
    None: not measured), would have fitted; ``"overrun"`` (the loop's own) otherwise."""
    if speed is not None and work_cpu_s * min(speed, 1.0) <= budget_s:
        return "slow"
    return "overrun"


@dataclass
class PeriodClock:
    """Holds ``period_s`` between the starts of the loop's cycles.

    Attributes:
        period_s: The period [s].
        late: (cycle, how late [s]) of every cycle that began after its deadline.
        missed: Cycles that began a whole period or more late.
        overruns: (cycle, the work's CPU time [s]) of the late cycles whose previous
            cycle's work took more CPU time than the period leaves, and would have at the
            machine's usual speed (the loop's own fault).
        slow: (cycle, the work's CPU time [s], the machine's speed) of the late cycles
            whose work took more CPU time than the period leaves only because the
            processor ran slow (the machine's; see the module).
        slow_spins: Spins that measured the machine below :data:`SPEED_SLOW` of its speed.
        speed_min: The slowest the spins measured the machine, as a share of its median
            speed (None before a median).
        work_cpu_hist: How many cycles' work took each CPU time (from a cycle's start
            to the next wait), in bins of :data:`WORK_BIN_S` (the last: that or more): a
            run of hours keeps a few kilobytes.
        work_cpu_max_s: The most any cycle's work took [s].
        work_full_hist, work_full_max_s: The same of each cycle's work at the processor's
            usual speed (its CPU time times the speed its probes measured, where that
            is under 1: what the loop's own code asks of the period).
    """

    period_s: float
    late: list[tuple[int, float]] = field(default_factory=list)
    missed: int = 0
    cycle: int = 0
    overruns: list[tuple[int, float]] = field(default_factory=list)
    slow: list[tuple[int, float, float]] = field(default_factory=list)
    slow_spins: int = 0
    speed_min: float | None = None
    work_cpu_hist: list[int] = field(default_factory=lambda: [0] * _WORK_BINS)
    work_cpu_max_s: float = 0.0
    work_full_hist: list[int] = field(default_factory=lambda: [0] * _WORK_BINS)
    work_full_max_s: float = 0.0
    _deadline: float | None = None
    _due: float | None = None
    _cpu_mark: float = 0.0
    starts: list[float] = field(default_factory=list)
    _rates: list[float] = field(default_factory=list)
    _rate_ref: float | None = None
    _fresh_rates: int = 0
    _speed: float | None = None  # the last spin's
    _probes: list[float] = field(default_factory=list)  # the probes' rates, as _rates
    _probe_ref: float | None = None
    _fresh_probes: int = 0
    _during: list[float] = field(default_factory=list)  # this cycle's probes' speeds
    _pending: tuple[int, float, list[float], bool] | None = None  # an over-budget cycle's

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
        """Whether ``cycle`` began late through the loop's own work (judged once the
        next spin has measured the machine: see :meth:`cause`)."""
        return self.cause(cycle) == "overrun"

    def cause(self, cycle: int) -> str | None:
        """Why ``cycle`` began late, where its work filled the period: ``"overrun"``
        (the loop's), ``"slow"`` (the machine's), ``"pending"`` (the spin after it, which
        judges it, has not come yet: until the next :meth:`wait`, or :meth:`settle`);
        None where the work fitted."""
        if self._pending is not None and self._pending[0] == cycle:
            return "pending"
        if any(c == cycle for c, _ in self.overruns[-4:]):
            return "overrun"
        if any(c == cycle for c, _, _ in self.slow[-4:]):
            return "slow"
        return None

    def settle(self) -> None:
        """Judges a cycle still pending by the speeds before and in it alone (the loop
        is over)."""
        if self._pending is not None:
            cycle, work_cpu, speeds, _ = self._pending
            self._pending = None
            self._judge(cycle, work_cpu, speeds)

    def _judge(self, cycle: int, work_cpu: float, speeds: list[float]) -> None:
        speed = _lower_median(speeds) if speeds else None
        if judge_overrun(work_cpu, speed, self.period_s - SPIN_S) == "slow":
            assert speed is not None
            self.slow.append((cycle, work_cpu, speed))
        else:
            self.overruns.append((cycle, work_cpu))

    def probe(self) -> None:
        """A short probe of the machine's speed within the work (:data:`PROBE_TURNS`
        turns of the spin's loop): the cycle is judged by these too."""
        clock, turns = time.monotonic, 0
        cpu = time.thread_time()
        while turns < PROBE_TURNS:
            clock()
            turns += 1
        rate = turns / max(time.thread_time() - cpu, 1e-9)
        ref, self._probe_ref, self._fresh_probes = _median_of(
            self._probes, rate, self._probe_ref, self._fresh_probes
        )
        if ref is not None:
            self._during.append(rate / ref)

    def _spun(self, turns: int, cpu_s: float) -> float | None:
        """The machine's speed the spin just done measured (None: too short a spin, or
        no median yet)."""
        if cpu_s < _SPIN_MIN_CPU_S:
            return None
        ref, self._rate_ref, self._fresh_rates = _median_of(
            self._rates, turns / cpu_s, self._rate_ref, self._fresh_rates
        )
        if ref is None:
            return None
        speed = turns / cpu_s / ref
        self.speed_min = speed if self.speed_min is None else min(self.speed_min, speed)
        self.slow_spins += speed < SPEED_SLOW
        return speed

    def work_figures_ms(self, full_speed: bool = False) -> dict[str, float]:
        """The work's CPU time per cycle: median, 99th percentile and largest [ms]
        (``full_speed``: at the processor's usual speed, :attr:`work_full_hist`)."""
        hist = self.work_full_hist if full_speed else self.work_cpu_hist
        top = self.work_full_max_s if full_speed else self.work_cpu_max_s
        n = sum(hist)

        def ms(q: float) -> float:  # the upper edge of the bin the quantile falls in
            seen = 0
            for i, count in enumerate(hist):
                seen += count
                if n and seen >= q * n:
                    return round(min((i + 1) * WORK_BIN_S, top) * 1e3, 3)
            return 0.0

        return {"median": ms(0.5), "p99": ms(0.99), "max": round(top * 1e3, 3)}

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
        probes = self._during
        speed = _lower_median(probes) if probes else 1.0
        full = work_cpu * min(speed, 1.0)
        self.work_full_hist[min(int(full / WORK_BIN_S), _WORK_BINS - 1)] += 1
        self.work_full_max_s = max(self.work_full_max_s, full)
        self._deadline += self.period_s
        self._due = self._deadline
        self.cycle += 1
        # the work's speed: its probes' (or, without any, the spin before it and after)
        before = self._during or ([] if self._speed is None else [self._speed])
        probed, self._during = bool(self._during), []
        turns, spin_cpu = 0, 0.0
        while True:
            left = self._deadline - time.monotonic()
            if left <= 0:
                break
            if left > SPIN_S:
                time.sleep(left - SPIN_S)
            elif turns:
                turns += 1
            else:
                turns, spin_cpu = 1, time.thread_time()
        now = time.monotonic()
        self.starts.append(now)
        lateness = now - self._deadline
        self._cpu_mark = time.thread_time()
        self._speed = self._spun(turns, self._cpu_mark - spin_cpu) if turns else None
        if self._pending is not None:  # the cycle before, judged by this spin too
            cycle, cpu, earlier, had_probes = self._pending
            self._pending = None
            after = [] if had_probes or self._speed is None else [self._speed]
            self._judge(cycle, cpu, [*earlier, *after])
        if lateness > 1e-4:
            self.late.append((self.cycle, lateness))
            if work_cpu > self.period_s - SPIN_S:
                self._pending = (self.cycle, work_cpu, before, probed)
            if lateness >= self.period_s:
                self.missed += 1
                # the ticks gone by are skipped; this cycle is the last one's
                skipped = math.floor(lateness / self.period_s)
                self._deadline += skipped * self.period_s
        return max(lateness, 0.0)


def _median_of(
    rates: list[float], rate: float, ref: float | None, fresh: int
) -> tuple[float | None, float | None, int]:
    """``rate`` into the ring ``rates`` (the last :data:`_SPEED_RING`); the median again
    every :data:`_SPEED_EVERY` new ones. Returns the reference to judge ``rate`` by
    (None: too few yet), the median kept and the new ones since it."""
    rates.append(rate)
    if len(rates) > _SPEED_RING:
        del rates[0]
    fresh += 1
    if ref is None or fresh >= _SPEED_EVERY:
        ref, fresh = sorted(rates)[len(rates) // 2], 0
    return (ref if len(rates) >= 8 else None), ref, fresh


def _lower_median(values: list[float]) -> float:
    """The median of ``values`` (the lower of the two middle ones of an even count: of
    two speeds, the slower)."""
    return sorted(values)[(len(values) - 1) // 2]
