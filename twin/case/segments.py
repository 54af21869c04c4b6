"""The scene's segments that arrive while a real-time loop runs, sampled in a thread.

Sampling a segment (its splines, :func:`control.path.prepare_segment`) takes several
milliseconds, most of a 7.1 ms period; a loop on real devices must not do it between two
ticks. :class:`SegmentPreparer` does it in a thread of its own (normal priority; under
SCHED_FIFO below the loop while a lockstep loop runs, :func:`hardware.realtime.raise_helpers`),
from the path's end as it is when asked; the loop attaches the result when it is ready
and still starts where the path ends (else it asks again from the new end), a few
periods later than the segment's arrival. Runs in simulated time sample in the loop, as
before: they wait for nothing, and the same scene gives the same run.
"""

from __future__ import annotations

import contextlib
import os
from concurrent.futures import Future, ThreadPoolExecutor

from control.errors import TwincellError
from control.path import PathEnd, PreparedSegment, Waypoints, prepare_segment

__all__ = ["SegmentError", "SegmentPreparer"]


class SegmentError(TwincellError):
    """A scene's segment could not join the path (its sampling failed).

    Attributes:
        segment: The segment in words (its number, labels and arrival time).
    """

    def __init__(self, segment: str, cause: Exception) -> None:
        super().__init__(f"{segment}: {cause}")
        self.segment = segment


def _normal_priority() -> None:
    """The worker thread off SCHED_FIFO (a thread inherits its creator's policy)."""
    if hasattr(os, "sched_setscheduler"):
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


class SegmentPreparer:
    """One worker thread sampling segments; started at once (its stack mapped before a
    real-time loop locks the memory)."""

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="twincell-segments", initializer=_normal_priority
        )
        self._pool.submit(lambda: None).result()  # the thread exists from here
        self._job: tuple[Waypoints, tuple[int, float], Future] | None = None

    def ready(self, end: PathEnd, w: Waypoints) -> PreparedSegment | None:
        """``w`` sampled to continue the path at ``end``, if that is done; else None,
        and the work is under way (asked again from ``end`` if the path's end moved)."""
        key = (end.segments, end.length_m)
        if self._job is not None:
            job_w, job_key, fut = self._job
            if job_w is w and job_key == key:
                # (kept while the end stays: asked ahead of the arrival, it is not redone)
                return fut.result() if fut.done() else None  # its error raised in the loop
            fut.cancel()
        self._job = (w, key, self._pool.submit(prepare_segment, end, w))
        return None

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
