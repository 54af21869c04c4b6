"""The loop's clock (hardware.clock): its grid of ticks, the late cycles and who made
them late: the loop's own work, the machine running slow, or the machine not running the
thread. Real time on the real monotonic clock; every loop bounded."""

from __future__ import annotations

import signal
import time

import pytest

from hardware.clock import SPIN_S, PeriodClock, judge_overrun
from hardware.realtime import realtime_section

_PRIORITY = 10
"""The clock tests' SCHED_FIFO priority: above the machine's ordinary work, below every
real-time thread of ours (hardware.realtime), which a test beside it may be running."""


def _busy_cpu(seconds: float) -> None:
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_period_clock_counts_a_stall_as_missed_and_recovers():
    """A cycle whose work stalls three periods (sleeping: no CPU time) is a missed
    period, not an overrun of the loop's work; the next deadlines stay on the grid of
    the first (the ticks gone by skipped, no catching up). A cycle whose work spins
    past the period is an overrun."""
    P = 0.004
    clock = PeriodClock(P)
    t0 = clock.start()
    for k in range(6):
        if k == 2:
            time.sleep(3.5 * P)  # a stall, off the CPU
        if k == 4:
            _busy_cpu(1.2 * P)  # work that fills more than the period
        clock.wait()
    assert clock.missed >= 1 and clock.cycle == 6
    assert len(clock.starts) == 7
    assert [c for c, _ in clock.overruns] == [5] and clock.overran(5) and not clock.overran(3)
    # on the first grid: the last tick a whole number of periods after the first
    phase = ((clock.tick - t0) / P) % 1.0
    assert min(phase, 1.0 - phase) < 1e-6
    assert clock.work_figures_ms()["max"] >= 1.2 * P * 1e3
    assert any(c == 3 for c, _ in clock.late)


def test_work_over_the_period_is_the_machines_only_where_it_would_have_fitted_at_full_speed():
    budget = 0.0071 - SPIN_S
    assert judge_overrun(0.010, None, budget) == "overrun"  # no yardstick: ours
    assert judge_overrun(0.010, 1.0, budget) == "overrun"
    assert judge_overrun(0.010, 0.5, budget) == "slow"  # 5 ms at full speed
    assert judge_overrun(0.010, 0.7, budget) == "overrun"  # 7 ms at full speed
    assert judge_overrun(0.010, 1.8, budget) == "overrun"  # a fast spin excuses nothing


def _turns(n: int) -> int:
    x = 0
    for i in range(n):
        x += i
    return x


def _per_turn() -> float:
    """The CPU time of one turn of :func:`_turns` here and now [s]."""
    t0 = time.thread_time()
    _turns(200_000)
    return (time.thread_time() - t0) / 200_000


class _Thief:
    """A thief of the thread's own CPU time: while on, a timer's signal whose handler
    burns ``burn_s`` of the thread's CPU time and sets the timer again ``gap_s`` from
    the handler's end (as a virtual CPU its host slows, which shows as no steal). Used
    as a context: the handler installed, and put back with the timer off after."""

    def __init__(self, burn_s: float, gap_s: float) -> None:
        self.burn_s, self.gap_s, self.on = burn_s, gap_s, False

    def _handler(self, signum, frame) -> None:
        _busy_cpu(self.burn_s)
        if self.on:
            signal.setitimer(signal.ITIMER_REAL, self.gap_s)

    def start(self) -> None:
        self.on = True
        signal.setitimer(signal.ITIMER_REAL, self.gap_s)

    def stop(self) -> None:
        self.on = False
        signal.setitimer(signal.ITIMER_REAL, 0.0)

    def __enter__(self) -> _Thief:
        self._old = signal.signal(signal.SIGALRM, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
        signal.signal(signal.SIGALRM, self._old)


def test_a_processor_that_does_less_per_cpu_second_is_the_machines_and_our_own_work_is_ours():
    """The clock's yardstick, its spin's turns per CPU second, against a thief of the
    thread's own CPU time (a timer's signal whose handler burns 0.1 ms of the thread's
    CPU time and sets the timer again 50 us on: the loop's own work, the spin's too, gets
    about a third of each CPU second, as on a virtual CPU its host slows, which shows as no
    steal; the thread under SCHED_FIFO, as the loop runs, so that the machine's ordinary
    work does not take the wall time between the thief's turns). The same work that fits the
    period at full speed fills it under the thief: the machine's, ``slow``. Then, the
    thief gone, work of ten periods' CPU time: the loop's own, ``overrun`` (unless the
    machine ran at a tenth of its speed then, which it does not here)."""
    P = 0.0071
    work_turns = int(0.5 * P / _per_turn())  # half the period at full speed
    clock = PeriodClock(P)
    with _Thief(1e-4, 5e-5) as thief, realtime_section(_PRIORITY, lock_memory=False):
        clock.start()
        for k in range(120):
            if k == 60:
                thief.start()
            if k == 63:
                _turns(work_turns)
            if k == 66:
                thief.stop()
            if k == 100:
                _busy_cpu(10 * P)
            clock.wait()
    slow = [(c, cpu, speed) for c, cpu, speed in clock.slow if c == 64]
    assert slow, (clock.slow, clock.overruns, clock.speed_min)
    _, cpu, speed = slow[0]
    assert cpu > P - SPIN_S and speed < 0.7 and cpu * speed < P - SPIN_S
    assert clock.cause(64) == "slow" and not clock.overran(64)
    assert [c for c, _ in clock.overruns] == [101], (clock.overruns, clock.slow)
    assert clock.cause(101) == "overrun" and clock.overran(101)
    assert clock.speed_min is not None and clock.speed_min < 0.7 and clock.slow_spins >= 1


def test_a_slowdown_within_the_work_alone_is_seen_by_the_probes_in_it():
    """The thief (0.1 ms of every 0.12: a processor at a sixth of its speed) only while
    the work runs, the spins on both sides at full speed: the probes the loop takes
    within its work (three, as the lockstep plant does) see it, and the cycle is the
    machine's (without them it would be ours); the work's figures at full speed fit."""
    P = 0.0071
    third = int(0.14 * P / _per_turn())  # the work, 0.4 of the period at full speed
    clock = PeriodClock(P)
    with _Thief(1e-4, 2e-5) as thief, realtime_section(_PRIORITY, lock_memory=False):
        clock.start()
        for k in range(80):
            if k == 63:
                thief.start()
            for _ in range(3):
                if k == 63:
                    _turns(third)
                clock.probe()
            if k == 63:
                thief.stop()
            clock.wait()
    assert clock.cause(64) == "slow", (clock.slow, clock.overruns)
    assert [c for c, _ in clock.overruns] == [], clock.overruns
    # the work's figures at the processor's usual speed: what the loop's own code took
    limit_ms = (P - SPIN_S) * 1e3
    assert clock.work_figures_ms()["max"] > limit_ms > clock.work_figures_ms(True)["max"]


def test_a_cycle_is_judged_after_the_spin_that_follows_it_or_at_the_end():
    """The over-long cycle is ``pending`` until the next spin has measured the machine;
    a run that ends there judges it by the spin before it alone."""
    P = 0.004
    clock = PeriodClock(P)
    clock.start()
    for _ in range(3):
        clock.wait()
    _busy_cpu(2 * P)
    clock.wait()
    assert clock.cause(clock.cycle) == "pending" and not clock.overran(clock.cycle)
    clock.settle()
    assert clock.cause(clock.cycle) == "overrun"
    assert clock.overran(clock.cycle)


@pytest.mark.parametrize("turns", [0, 1])
def test_a_spin_too_short_to_measure_judges_nothing(turns):
    clock = PeriodClock(0.004)
    assert clock._spun(turns, 1e-5) is None and clock.speed_min is None
