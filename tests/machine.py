"""Real-time tests on a shared virtual machine. Its vCPUs are now and then descheduled
for tens of milliseconds (the hypervisor's steal, /proc/stat): no scheduling inside the
guest holds a 7.1 ms period through that, and SCHED_FIFO (which these tests' loops and
emulators run under) does not change it.

So a real-time check may be run once more, but only for what the machine caused, and
never quietly:

- a failure of the machine's timing (:class:`TimingError`, raised by :func:`timing`:
  a period missed because the thread was not running, a reply late; or a start ended by
  the controller's missed communications, :class:`StartError`) is run again; so is any
  failure during whose try the machine was away for a meaningful share of the wall time
  (:data:`STEAL_SHARE`): the hypervisor's steal (/proc/stat), or the stalls a witness
  saw (:mod:`hardware.stalls`: a top-priority thread on each CPU that was not run,
  which also counts what this kind of host takes without calling it steal);
- any other failure (an assertion on figures with the machine quiet) fails at once;
- the second try runs in a fresh folder (a check that takes one argument is given it), so
  the first try's files cannot satisfy it;
- each retry is a warning in the test's report (it survives a pass) and counted in the
  suite's summary (conftest.py); a skip only where both tries failed on timing with the
  machine away a meaningful share of each try's own window, or with the stop's missed
  periods the witness's stalls (:attr:`TimingError.witnessed`).
"""

from __future__ import annotations

import inspect
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import pytest

from hardware.realtime import stolen_s
from hardware.stalls import StallWitness
from twin.plants.start import StartError

T = TypeVar("T")

STEAL_SHARE = 0.02
"""The share of a try's wall time the hypervisor must have stolen for its failure to be
the machine's [1]: 2 % (a run's loop misses its period when one steal takes more than a
period's spare; passing synchronized runs lose 0.1 %, failing ones on a loaded host 2-8 %)."""

CURRENT: dict[str, object] = {}
"""The running test's node and its tmp_path_factory (conftest.py sets them)."""


class TimingError(AssertionError):
    """A check of the machine's timing failed (a missed period, a late reply): the
    machine's, if it stole time meanwhile; see the module. ``witnessed``: most of what
    failed the check coincided with stalls the witness saw (hardware.stalls)."""

    def __init__(self, what: str = "", witnessed: bool = False) -> None:
        super().__init__(what)
        self.witnessed = witnessed


class RealTimeRetry(UserWarning):
    """A real-time check was run once more (see the module)."""


def timing(ok: bool, what: object = "", witnessed: bool = False) -> None:
    """Assert ``ok``, a check of the machine's timing (see :class:`TimingError`)."""
    if not ok:
        raise TimingError(str(what), witnessed)


def _machine_caused(e: BaseException, away: float, wall: float) -> bool:
    share = away / wall if wall > 0 else 0.0
    return isinstance(e, TimingError | StartError) or share >= STEAL_SHARE


def _fresh(tag: str) -> Path | None:
    factory = CURRENT.get("tmp_path_factory")
    return factory.mktemp(tag) if factory is not None else None


def _call(check: Callable, folder: Path | None):
    takes_folder = len(inspect.signature(check).parameters) == 1
    return check(folder) if takes_folder else check()


class MachineWindow:
    """A stretch of a test (a try): the hypervisor's steal and the witness's stalls over
    it (a context manager)."""

    def __enter__(self) -> MachineWindow:
        self.witness = StallWitness().start()
        self.stolen0, self.t0 = stolen_s(), time.monotonic()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stolen = stolen_s() - self.stolen0
        self.wall = time.monotonic() - self.t0
        self.stalled = self.witness.stalled_s(self.t0, self.t0 + self.wall)
        self.witness.close()

    @property
    def away(self) -> float:
        """The longer of the two measures of the machine's absence [s]."""
        return max(self.stolen, self.stalled)

    def said(self) -> str:
        return (
            f"{self.stolen * 1e3:.0f} ms of {self.wall:.1f} s stolen by the hypervisor, "
            f"{self.stalled * 1e3:.0f} ms stalled (the witness)"
        )


def real_time(check: Callable[..., T]) -> T:
    """Run ``check`` (a run and its assertions; given a fresh folder where it takes one
    argument); once more where its failure is the machine's (see the module)."""
    folder = _fresh("try1")
    try:
        with (first := MachineWindow()):
            return _call(check, folder)
    except (AssertionError, StartError) as e:
        said = str(e).splitlines()[0][:200] if str(e) else type(e).__name__
        if not _machine_caused(e, first.away, first.wall):
            raise
        kind = "timing" if isinstance(e, TimingError | StartError) else "check"
        msg = (
            f"real-time {kind} failure ({said}); {first.said()} meanwhile; run once more "
            "in a fresh folder"
        )
        warnings.warn(RealTimeRetry(msg), stacklevel=2)
        node = CURRENT.get("node")
        if node is not None:
            node.user_properties.append(("real_time_retry", msg))
        first_e = e
    folder = _fresh("try2")
    try:
        with (second := MachineWindow()):
            return _call(check, folder)
    except (AssertionError, StartError) as e:
        timing_failure = isinstance(e, TimingError | StartError)
        away = first.away / first.wall >= STEAL_SHARE and second.away / second.wall >= STEAL_SHARE
        witnessed = all(getattr(x, "witnessed", False) for x in (first_e, e))
        if not (timing_failure and (away or witnessed)):
            raise
        pytest.skip(
            f"the machine was away during both tries ({first.said()}; {second.said()}"
            f"{'; the stops came in its stalls' if witnessed else ''}): it cannot hold a "
            f"real-time period now (the second failed on timing: {str(e).splitlines()[0][:200]})"
        )
