"""SIGTERM, SIGINT and SIGHUP as a flag: the one place a run's signals are handled.

A handler that raised (as Python's own SIGINT handler raises KeyboardInterrupt) would
raise wherever the main thread happens to be: inside a compiled function (numba's
dispatcher then reports a ``SystemError``), in a ``finally``, in a pipe's write. As
ros2_control and every real-time loop do it, the handler here only records the signal
and returns; the code that can end cleanly looks at the flag at a point of its own
choosing (the case loop once a period, before the period's work; the side-by-side
runner as it waits for its workers; the camera's hand-over as it waits for the worker)
and raises :class:`SignalStopError` there, in plain Python, which ends the case through
the decelerating stop with its record. A second signal while stopping is counted and
changes nothing: the record is never lost to it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from control.errors import TwincellError

__all__ = ["FLAG", "SIGNALS", "SignalFlag", "SignalStopError", "blocked", "signals_as_flag"]

SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
"""The signals that end a run (a service manager's stop, Ctrl-C, the terminal closing)."""

_HOW = {
    signal.SIGINT: ("interrupted", "interrupted (Ctrl-C)"),
    signal.SIGTERM: ("terminated", "terminated (SIGTERM)"),
    signal.SIGHUP: ("hung_up", "hung up (SIGHUP: the terminal closed)"),
}


class SignalStopError(TwincellError):
    """A signal asked the run to end: raised where the flag is looked at, never from a
    handler. ``how``: ``interrupted``, ``terminated`` or ``hung_up`` (a case's
    ``end.how``)."""

    def __init__(self, why: str, how: str) -> None:
        super().__init__(why)
        self.how = how


class SignalFlag:
    """The signals received, first one first (see the module)."""

    def __init__(self) -> None:
        self.signum: int | None = None  # the first signal's number (None: none yet)
        self.count = 0  # all the signals received

    def record(self, signum: int, frame: object = None) -> None:
        """The handler: the signal noted, nothing else."""
        self.count += 1
        if self.signum is None:
            self.signum = signum

    @property
    def raised(self) -> bool:
        return self.signum is not None

    @property
    def how(self) -> str:
        return _HOW.get(self.signum, ("terminated", ""))[0]

    @property
    def why(self) -> str:
        if self.signum is None:
            return ""
        return _HOW.get(self.signum, ("", f"signal {self.signum}"))[1]

    def check(self) -> None:
        """Raise :class:`SignalStopError` if a signal came (call where ending is clean)."""
        if self.signum is not None:
            raise SignalStopError(self.why, self.how)

    def exit_code(self) -> int:
        """The shell's code for a run ended by the signal (128 + its number)."""
        return 128 + int(self.signum) if self.signum is not None else 0

    def clear(self) -> None:
        self.signum, self.count = None, 0


FLAG = SignalFlag()
"""The process's flag (a signal goes to the process: one flag)."""

_depth = 0
_saved: dict[int, object] = {}


@contextlib.contextmanager
def signals_as_flag() -> Iterator[SignalFlag]:
    """:data:`SIGNALS` recorded in :data:`FLAG` while inside (re-entrant: the outermost
    installs the handlers, on a fresh flag, and puts the old ones back; off the main
    thread, where handlers cannot be set, the flag is only shared)."""
    global _depth
    main = threading.current_thread() is threading.main_thread()
    if main and _depth == 0:
        FLAG.clear()
        for sig in SIGNALS:
            _saved[sig] = signal.signal(sig, FLAG.record)
    _depth += 1 if main else 0
    try:
        yield FLAG
    finally:
        if main:
            _depth -= 1
            if _depth == 0:
                for sig, old in _saved.items():
                    signal.signal(sig, old)
                _saved.clear()


@contextlib.contextmanager
def blocked() -> Iterator[None]:
    """:data:`SIGNALS` held back in this thread while inside (a child process being
    started here is not left half made by a handler); a signal that came meanwhile is
    delivered on leaving. A child spawned inside starts with them blocked (the mask is
    inherited through fork and exec), until it ignores them itself, before its imports
    (twin/cli/launch.py as ``__mp_main__``, twin/recording/writer.py): a Ctrl-C to the run's
    process group during its interpreter's start cannot leave a traceback.

    Multiprocessing's resource tracker is started first, outside: starting it unblocks
    SIGINT and SIGTERM in the starting thread (Python 3.11's ``ensure_running``), which
    inside would leave the first child spawned here open to them."""
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
