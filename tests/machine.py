"""Real-time tests on a shared virtual machine. Its vCPUs are now and then descheduled
for tens of milliseconds (the hypervisor's steal, /proc/stat): no scheduling inside the
guest holds a 7.1 ms period through that, and SCHED_FIFO (which these tests' loops and
emulators run under) does not change it. A real-time check that fails is therefore run
once more, and that run must pass; a deterministic failure (the code's) fails both.
What it asserts is not loosened."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

_STAT = Path("/proc/stat")


def stolen_ticks() -> int:
    """CPU time stolen from this machine so far [clock ticks] (0 where unknown)."""
    try:
        fields = _STAT.read_text().splitlines()[0].split()
    except OSError:
        return 0
    return int(fields[8]) if len(fields) > 8 else 0


def real_time(check: Callable[[], T]) -> T:
    """Run ``check`` (a run and its assertions); if it fails, once more (which must
    pass), saying on stderr whether the hypervisor stole time meanwhile."""
    before = stolen_ticks()
    try:
        return check()
    except AssertionError as e:
        stolen = stolen_ticks() - before
        print(
            f"real-time check failed ({str(e).splitlines()[0][:200]}); {stolen} ticks "
            "stolen by the hypervisor meanwhile; running it once more",
            file=sys.stderr,
        )
    return check()
