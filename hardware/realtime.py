"""Real-time scheduling for the loops that hold a device's period, as ros2_control's
controller manager asks for it: ``SCHED_FIFO`` at a settable priority for the calling
thread, and all of the process's memory locked (``mlockall``), each where the OS permits
(root, or CAP_SYS_NICE and CAP_IPC_LOCK). Where it refuses, one warning line says so and
the loop goes on at normal priority.

On Linux the policy belongs to a thread: :func:`enter_realtime` sets the calling
thread's, :func:`leave_realtime` puts back what it found; :func:`make_process_realtime`
sets another process's (an emulator's); :func:`raise_helpers` the loop's process's other
threads' while it runs. :func:`stolen_s` reads how much time a hypervisor
has taken from this machine's virtual CPUs (the stalls no scheduling inside prevents).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

__all__ = [
    "DEFAULT_PRIORITY",
    "EMULATOR_PRIORITY",
    "HELPER_PRIORITY",
    "RealtimeState",
    "SWITCH_INTERVAL_S",
    "enter_realtime",
    "leave_realtime",
    "lower_helpers",
    "make_process_realtime",
    "raise_helpers",
    "realtime_refused",
    "realtime_section",
    "stolen_s",
]

DEFAULT_PRIORITY = 80
"""SCHED_FIFO priority of a lockstep loop (1..99; ros2_control's default is 50, the
kernel's interrupt threads run at 50)."""

SWITCH_INTERVAL_S = 2e-4
"""CPython's thread switch interval while a real-time loop runs [s]."""

EMULATOR_PRIORITY = 70
"""The emulated devices run above any ordinary process (so a busy machine cannot slow
them, as it could not slow real devices) but below the loop that talks to them: an
emulated board catching up on its lag, at 2.7 times real time, must not preempt the loop
for milliseconds (a real board has a core of its own). The loop waits for their replies
with the CPU free, so they answer at once all the same."""

HELPER_PRIORITY = 72
"""The SCHED_FIFO priority the loop's process's other Python threads get while a real-time
loop runs (:func:`raise_helpers`: the segments' sampler, the camera's requests, the parts
log; the conveyor emulator's reader), below the controller emulator's thread and the
loop. They share the interpreter's lock with the loop: at normal priority, one that an
ordinary process preempts while it holds the lock keeps the loop waiting for it until the
scheduler gives it a CPU again, milliseconds on a busy machine (a command that goes out
late). The same holds of any process above them: so they run above the emulated board's
process too (:data:`EMULATOR_PRIORITY`, which shares no lock with the loop and at half a
core busy would keep such a thread off its CPU), and the loop has the lock back within
the switch interval."""

_MCL_CURRENT, _MCL_FUTURE = 1, 2
_PROC_STAT = "/proc/stat"


def stolen_s() -> float:
    """CPU time stolen from this (virtual) machine since boot, all CPUs [s]: the steal
    field of /proc/stat, in clock ticks (10 ms); 0.0 where the OS does not say."""
    try:
        with open(_PROC_STAT) as f:
            fields = f.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


@dataclass
class RealtimeState:
    """What :func:`enter_realtime` got, for the run's summary and for undoing it.

    Attributes:
        requested: Real time was asked for.
        fifo: SCHED_FIFO is in force for the thread.
        priority: Its priority (None when not in force).
        memory_locked: mlockall succeeded.
        refused: What the OS refused, in words.
    """

    requested: bool
    fifo: bool = False
    priority: int | None = None
    memory_locked: bool = False
    refused: list[str] = field(default_factory=list)
    _previous: tuple[int, int] | None = None
    _locked: bool = False
    _switch_s: float | None = None

    def summary(self) -> dict[str, object]:
        return {
            "requested": self.requested,
            "sched_fifo": self.fifo,
            "priority": self.priority,
            "memory_locked": self.memory_locked,
            "refused": list(self.refused),
        }


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name, use_errno=True) if name else None


def enter_realtime(
    priority: int = DEFAULT_PRIORITY,
    lock_memory: bool = True,
    requested: bool = True,
    quiet: bool = False,
) -> RealtimeState:
    """Put the calling thread under SCHED_FIFO at ``priority`` and lock the process's
    memory, where permitted; prints one warning line for what was refused.

    Args:
        priority: SCHED_FIFO priority, 1..99.
        lock_memory: Also lock all current and future memory (mlockall).
        requested: False: do nothing, and say so (``--no-realtime``).
        quiet: No warning for what was refused (the caller says it).
    """
    state = RealtimeState(requested=requested)
    if not requested:
        return state
    if not 1 <= priority <= 99:
        raise ValueError(f"priority: expected 1..99, got {priority}")
    # Another thread of the process (sampling a segment) holds the interpreter's lock
    # for at most this once the loop asks for it (CPython's default: 5 ms, most of a
    # period).
    state._switch_s = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    if not hasattr(os, "sched_setscheduler"):
        state.refused.append("SCHED_FIFO: not on this OS")
    else:
        previous = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as e:
            state.refused.append(f"SCHED_FIFO: {e.strerror} (needs root or CAP_SYS_NICE)")
        else:
            state.fifo, state.priority, state._previous = True, priority, previous
    if lock_memory:
        libc = _libc()
        if libc is None:
            state.refused.append("mlockall: no C library found")
        elif libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            state.refused.append(f"mlockall: {os.strerror(err)} (needs CAP_IPC_LOCK)")
        else:
            state.memory_locked = state._locked = True
    if state.refused and not quiet:
        logging.getLogger("twincell.realtime").warning(
            f"twincell: warning: real time refused ({'; '.join(state.refused)}); "
            "the loop runs at normal priority"
        )
    return state


def leave_realtime(state: RealtimeState) -> None:
    """Undo :func:`enter_realtime` for the calling thread (the policy it had before, and
    the memory unlocked); the state keeps saying what was in force."""
    if state._switch_s is not None:
        sys.setswitchinterval(state._switch_s)
        state._switch_s = None
    if state._previous is not None:
        policy, prio = state._previous
        os.sched_setscheduler(0, policy, os.sched_param(prio))
        state._previous = None
    if state._locked:
        libc = _libc()
        if libc is not None:
            libc.munlockall()
        state._locked = False


def realtime_refused(priority: int = DEFAULT_PRIORITY) -> str | None:
    """Why this process may not run a thread under SCHED_FIFO at ``priority``, in words, or
    None where it may: tried on the calling thread and put back at once."""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO: not on this OS"
    previous = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    if previous[0] == os.SCHED_FIFO:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as e:
        return f"SCHED_FIFO: {e.strerror} (needs root or CAP_SYS_NICE)"
    os.sched_setscheduler(0, previous[0], os.sched_param(previous[1]))
    return None


def raise_helpers(priority: int = HELPER_PRIORITY) -> list[tuple[int, int, int]]:
    """Every other Python thread of this process that runs at normal priority put under
    SCHED_FIFO at ``priority`` (see :data:`HELPER_PRIORITY`), where permitted; threads
    already under a real-time policy (the emulators') are left as they are. Returns what
    :func:`lower_helpers` puts back: (thread id, policy, priority) of each one raised."""
    if not hasattr(os, "sched_setscheduler"):
        return []
    raised = []
    me = threading.get_native_id()
    for t in threading.enumerate():
        tid = t.native_id
        if tid is None or tid == me:
            continue
        try:
            policy = os.sched_getscheduler(tid)
            if policy not in (os.SCHED_OTHER, os.SCHED_BATCH):
                continue
            prio = os.sched_getparam(tid).sched_priority
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:  # (it ended meanwhile, or the OS refuses)
            continue
        raised.append((tid, policy, prio))
    return raised


def lower_helpers(raised: list[tuple[int, int, int]]) -> None:
    """Put back the threads :func:`raise_helpers` raised (those still running)."""
    for tid, policy, prio in raised:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(tid, policy, os.sched_param(prio))


def make_process_realtime(pid: int, priority: int = EMULATOR_PRIORITY) -> bool:
    """SCHED_FIFO for process ``pid``'s main thread (0: the calling thread), silently,
    where permitted; True if it took."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except OSError:
        return False
    return True


@contextmanager
def realtime_section(
    priority: int = DEFAULT_PRIORITY, lock_memory: bool = True
) -> Iterator[RealtimeState]:
    """:func:`enter_realtime` for the calling thread for the ``with`` block, then
    :func:`leave_realtime` (a host loop that talks to a device, a test's included).
    Locking a large process's memory takes up to a second: enter before a device's
    timers run, or pass ``lock_memory=False``."""
    state = enter_realtime(priority, lock_memory=lock_memory)
    try:
        yield state
    finally:
        leave_realtime(state)
