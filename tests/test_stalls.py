"""The stall witness (hardware.stalls, build/firmware/stall_witness): the machine's own
stalls, measured by a top-priority thread on each CPU, and a lockstep miss judged by them.

A stall is made for real: the witness's process stopped (SIGSTOP) for a known stretch
is, to its threads, exactly a virtual CPU taken away by the hypervisor: each wakes late
by that stretch."""

from __future__ import annotations

import os
import signal
import time

import pytest

from hardware.clock import PeriodClock
from hardware.stalls import StallWitness
from twin.plants.lockstep_report import _LockstepReport

_STOP_S = 0.06


def _stopped(witness: StallWitness) -> tuple[float, float]:
    """The witness's process stopped for :data:`_STOP_S`; when [s, monotonic]."""
    pid = witness._proc.pid
    t0 = time.monotonic()
    os.kill(pid, signal.SIGSTOP)
    time.sleep(_STOP_S)
    os.kill(pid, signal.SIGCONT)
    t1 = time.monotonic()
    time.sleep(0.02)  # (its threads wake and write)
    return t0, t1


@pytest.fixture
def witness():
    w = StallWitness().start()
    if not w.watching:
        w.close()
        pytest.fail("the stall witness is not watching (is build/firmware/stall_witness built?)")
    yield w
    w.close()


def test_a_stopped_witness_reports_the_stretch_on_every_cpu(witness):
    time.sleep(0.05)
    t0, t1 = _stopped(witness)
    stalls = witness.stalls()
    long = [s for s in stalls if s.length_s > 0.8 * _STOP_S]
    assert {s.cpu for s in long} == set(range(witness.cpus)), stalls
    for s in long:  # within the stop, give or take a wake
        assert t0 - 0.002 <= s.start and s.end <= t1 + 0.01, (s, t0, t1)
    assert witness.stalled_s(t0, t1) > 0.8 * _STOP_S
    # outside the stop, nothing of that length
    assert witness.stalled_s(t1 + 0.01, time.monotonic()) < 0.8 * _STOP_S
    summary = witness.summary()
    assert summary["watching"] and summary["stalls"] >= witness.cpus
    assert summary["longest_ms"] >= 0.8 * _STOP_S * 1e3


def test_a_closed_witness_keeps_what_it_saw_and_a_bad_threshold_is_refused(witness):
    t0, t1 = _stopped(witness)
    witness.close()
    assert witness.stalled_s(t0, t1) > 0.8 * _STOP_S
    with pytest.raises(ValueError, match="threshold_s"):
        StallWitness(threshold_s=0.0)


class _Judge(_LockstepReport):
    """A lockstep plant's judgement of its misses alone (twin.plants.lockstep_report),
    on a real clock and a real witness."""

    def __init__(self, witness: StallWitness) -> None:
        self.clock = PeriodClock(0.0071)
        self.witness = witness
        self.miss_periods: dict[str, int] = {}
        self.miss_log: list[dict] = []
        self._unjudged: list = []


def test_a_miss_in_a_stall_is_the_machines_and_one_outside_keeps_its_cause(witness):
    t0, t1 = _stopped(witness)
    judge = _Judge(witness)
    after = time.monotonic() + 1.0
    judge._unjudged = [
        (10, 0.008, t0 + 0.02, t0 + 0.035),  # its command late in the stall
        (20, 0.008, after, after + 0.015),  # late, no stall then
        (30, 0.0, after + 0.1, after + 0.1071),  # on its tick
    ]
    judge._judge_misses(final=True)
    said = (judge.miss_periods, t0, t1, witness.stalls()[-6:])
    assert judge.miss_periods == {"stalled": 1, "late": 1, "on_time": 1}, said
    first = judge.miss_log[0]
    assert first["cause"] == "stalled" and first["stalled_ms"] >= 0.5 * 7.1, judge.miss_log
