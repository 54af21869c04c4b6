"""A run's helper processes end with the process that started them.

A run's main process starts helpers: the cases side by side (forked pool workers and
the manager of their shared progress), the q7 planner's process, a study's or a
campaign's pool of trial runs. Python's pools end their workers when the main process
ends in an orderly way, but not when it is killed (SIGKILL, the kernel's OOM killer, a
crash in compiled code): the workers hold both ends of their task queue, so they wait on
it for ever, and a case's worker goes on simulating with no one to hand its result to
(seen: `twincell run -j 2` SIGKILLed left three processes of 400 MB each, for good).

Linux tells a process when its parent ends, with a signal of the child's choosing
(``prctl(PR_SET_PDEATHSIG)``): a case's worker asks for SIGTERM, which its flag
(:mod:`twin.signals`) turns into the end of its case with the record kept; a helper
with nothing of its own to keep (the planner, the manager, a trial's pool worker, each
of which ignores SIGTERM) asks for SIGKILL. Elsewhere nothing is asked (the pools' own
orderly ends still hold).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

__all__ = ["end_with_parent", "parent_gone"]

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def end_with_parent(parent_pid: int, sig: int = signal.SIGKILL) -> bool:
    """This process is sent ``sig`` when its parent, ``parent_pid``, ends (Linux; called
    first thing in the child). Where the parent ended before the call, ``sig`` now.
    False where the OS cannot do it (not Linux, or prctl refused)."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        return False
    if parent_gone(parent_pid):  # (it ended before the call: nobody will signal it)
        os.kill(os.getpid(), sig)
    return True


def parent_gone(parent_pid: int) -> bool:
    """Whether this process's parent is no longer ``parent_pid`` (it ended: an orphan is
    handed to init or a subreaper)."""
    return os.getppid() != parent_pid
