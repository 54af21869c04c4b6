"""What the machine itself did during a real-time test: the CPU time its hypervisor
stole (``/proc/stat``). A virtual machine's vCPU is now and then descheduled for tens of
milliseconds; no scheduling inside the guest can hold a 7.1 ms period through that, so
a real-time test that missed its period while time was being stolen is run once more
(and must pass then), rather than loosening what it asserts."""

from __future__ import annotations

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
    """Run ``check`` (a run and its assertions); when it fails while the hypervisor stole
    time from the machine, run it once more, and that run must pass."""
    before = stolen_ticks()
    try:
        return check()
    except AssertionError:
        if stolen_ticks() == before:
            raise  # the machine was ours all along: the failure is the code's
    return check()
