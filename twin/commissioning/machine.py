"""This machine checked for the lockstep loop: SCHED_FIFO and memory locking granted or
refused (and how to grant them), the monotonic clock's resolution, and how late a
thread under them wakes at the controller's period, measured here."""

from __future__ import annotations

import sys
import time

import numpy as np

from hardware.realtime import DEFAULT_PRIORITY, enter_realtime, leave_realtime
from twin.commissioning.verdicts import Verdict, passed

__all__ = ["TICKS", "check_machine"]

TICKS = 140
"""Periods timed (a second of the CR750-D's 7.1 ms)."""


def check_machine(period_s: float, priority: int = DEFAULT_PRIORITY) -> list[Verdict]:
    """The verdicts on this machine's real-time rights and clock, for a loop of
    ``period_s`` [s] at SCHED_FIFO ``priority``."""
    state = enter_realtime(priority, lock_memory=True, quiet=True)
    try:
        late = _ticks(period_s)
    finally:
        leave_realtime(state)
    grant = f"sudo setcap cap_sys_nice,cap_ipc_lock+ep {sys.executable} (or run as root)"
    out = [
        passed("machine: SCHED_FIFO", f"granted, priority {state.priority}")
        if state.fifo
        else Verdict(
            "machine: SCHED_FIFO",
            "warn",
            "refused: " + "; ".join(r for r in state.refused if "mlockall" not in r),
            f"grant CAP_SYS_NICE: {grant}",
        ),
        passed("machine: memory lock", "granted (mlockall)")
        if state.memory_locked
        else Verdict(
            "machine: memory lock",
            "warn",
            "refused: " + "; ".join(r for r in state.refused if "mlockall" in r),
            f"grant CAP_IPC_LOCK: {grant}",
        ),
    ]
    res = time.clock_getres(time.CLOCK_MONOTONIC)
    p99 = float(np.percentile(late, 99))
    found = (
        f"resolution {1e9 * res:.0f} ns; woken at a {1000 * period_s:.1f} ms tick late by "
        f"{1e6 * float(np.median(late)):.0f} us median, {1e6 * p99:.0f} us p99, "
        f"{1e6 * float(np.max(late)):.0f} us worst of {TICKS}"
    )
    if p99 > 0.2 * period_s:
        out.append(
            Verdict(
                "machine: clock",
                "warn",
                found,
                "ticks come late: grant real time (above) and keep other work off this PC",
            )
        )
    else:
        out.append(passed("machine: clock", found))
    return out


def _ticks(period_s: float) -> np.ndarray:
    """How late this thread woke at each of :data:`TICKS` deadlines a period apart [s]:
    asleep to each (the lockstep's clock spins its last 0.8 ms, which this does not, so
    that a check beside a running cell takes no core from it)."""
    t0 = time.monotonic()
    late = np.empty(TICKS)
    for k in range(TICKS):
        deadline = t0 + (k + 1) * period_s
        time.sleep(max(0.0, deadline - time.monotonic()))
        late[k] = max(0.0, time.monotonic() - deadline)
    return late
