"""Real-time tests on a shared virtual machine. Its vCPUs are now and then descheduled
for tens of milliseconds (the hypervisor's steal, /proc/stat): no scheduling inside the
guest holds a 7.1 ms period through that, and SCHED_FIFO (which these tests' loops and
emulators run under) does not change it. A real-time check that fails is therefore run
once more, and that run must pass; a deterministic failure (the code's) fails both.
A stall in the move to the path's start can also end the run before its assertions
(the controller's missed communications stop it: :class:`StartError`); that too is
run once more. What it asserts is not loosened."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

from hardware.realtime import stolen_s
from twin.plants.start import StartError

T = TypeVar("T")


def real_time(check: Callable[[], T]) -> T:
    """Run ``check`` (a run and its assertions); if it fails, once more (which must
    pass), saying on stderr whether the hypervisor stole time meanwhile."""
    before = stolen_s()
    try:
        return check()
    except (AssertionError, StartError) as e:
        stolen = stolen_s() - before
        print(
            f"real-time check failed ({str(e).splitlines()[0][:200]}); {stolen * 1e3:.0f} "
            "ms stolen by the hypervisor meanwhile; running it once more",
            file=sys.stderr,
        )
    return check()
