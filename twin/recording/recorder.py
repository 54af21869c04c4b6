"""A case's recording, from the case loop's side: what it sends to the recording process
(:mod:`twin.recording.writer`) and how.

Every ``every``-th period's row (the CSV's, :data:`twin.runfolder.layout.CSV_COLUMNS`), each
event, each picture and each stretch of path that joins go down a pipe to the process
(:mod:`twin.recording.wire`): a period's frame is a few hundred packed bytes and one
system call. On a wall clock (lockstep) the loop never waits for the pipe: where it is
full (the process has fallen behind), a period is dropped and counted, and an event, a
picture or a stretch of path waits in a backlog (up to :data:`BACKLOG_BYTES`) and goes
with a later period; the summary says how many were dropped (``recording.dropped``). In
simulated time (the twin alone, the kinematic stand-in) nothing is dropped: the loop
waits for room, which it seldom needs to (the recording keeps up: bench_recording).
"""

from __future__ import annotations

import collections
import contextlib
import fcntl
import logging
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from twin.recording.model import cell_model
from twin.recording.wire import item_frame, period_frame
from twin.recording.writer import Setup, process_main
from twin.signals import blocked

__all__ = ["BACKLOG_BYTES", "DEFAULT_HZ", "CaseRecording", "every_periods"]

BACKLOG_BYTES = 64 * 1024 * 1024
"""The most bytes of events, pictures and path waiting for the pipe, beyond which they
are dropped."""

PIPE_BYTES = 1024 * 1024
"""The pipe's capacity asked of the OS (Linux's most for a user; else its default)."""

DEFAULT_HZ = 30.0
"""The recording's default rate of periods [1/s] (the CSV keeps every period)."""

_F_SETPIPE_SZ = 1031  # (Linux's fcntl to size a pipe)


def every_periods(dt_s: float, hz: float) -> int:
    """The recording's decimation: every how many periods of ``dt_s`` [s] for ``hz``."""
    if not hz > 0:
        raise TwincellError(f"--mcap-hz: expected a positive rate, got {hz:g}")
    return max(1, round(1.0 / (hz * dt_s)))


class CaseRecording:
    """The MCAP of one case (``path``), and with ``live`` (host, port) the same channels
    served to Foxglove over its WebSocket; ``every``: the periods recorded (each
    ``every``-th, from the first); ``wall_clock``: times from the monotonic clock (a
    lockstep run), else the simulated time."""

    def __init__(
        self,
        scene,
        case: str,
        path: Path,
        every: int = 1,
        live: tuple[str, int] | None = None,
        wall_clock: bool = False,
    ) -> None:
        self.path, self.case, self.every, self.wall_clock = Path(path), case, int(every), wall_clock
        self._axis = scene.axis
        self.dropped = 0
        self.sent = 0
        self.port: int | None = None
        self._path_sent = 0
        self._start_ns: int | None = None  # monotonic ns at t = 0 (a wall-clock run)
        self._pending = b""  # what is left of a frame the pipe took in part
        self._backlog: collections.deque[bytes] = collections.deque()
        self._backlog_bytes = 0
        # a process started afresh (not forked: the case's process would pay for each
        # page it writes while a fork shares them), fed by a pipe it alone reads
        ctx = multiprocessing.get_context("spawn")
        reader, writer = ctx.Pipe(duplex=False)
        said, ready = ctx.Pipe(duplex=False)  # (no queue: its lock would start a tracker)
        setup = Setup(str(self.path), case, cell_model(scene), live, os.getpid(), wall_clock)
        self._proc = ctx.Process(
            target=process_main, args=(setup, reader, ready), name=f"twincell-record-{case}"
        )
        with blocked():  # (the child ignores the run's signals itself: writer.py's top)
            self._proc.start()
        reader.close()
        ready.close()
        self._conn, self._fd = writer, writer.fileno()
        with contextlib.suppress(OSError):
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, PIPE_BYTES)
        # on a wall clock the loop never waits for the pipe; in simulated time it waits
        # for room (nothing to lose a period for; the recording keeps up: benchmark)
        os.set_blocking(self._fd, not wall_clock)
        self._ready = said
        self.error: str | None = None
        self._said = 0  # what the process has said so far (its start, an error)
        if live is None:
            return  # (the case starts meanwhile; the pipe holds what comes first)
        # the live view's address is the user's to know before the case starts
        how, detail = self._hear(120.0) or ("error", "it did not start within 120 s")
        self._said += 1
        if how != "ok":
            self._end_process(5.0)
            raise TwincellError(f"{self.path}: the recording could not start: {detail}")
        self.port = detail

    # --- from the case loop: never waits ---------------------------------------------

    def period(self, k: int, t_s: float, row: list[float], part) -> None:
        """Period ``k`` at ``t_s`` [s], its CSV ``row``; ``part``: (index, q7 when it
        arrived [m]) of the scene's part in the cell, or None."""
        if k % self.every:
            return
        frame = period_frame(self._stamp(t_s, now=True), row, part)
        if not self.wall_clock:
            self._write_all(frame)
            return
        if self._pending or self._backlog:
            self._pump()
        if self._pending or not self._write(frame):  # (the pipe is full: let go)
            self.dropped += 1

    def event(self, t_s: float, event: dict) -> None:
        self._later(item_frame(b"e", self._stamp(t_s), event))

    def picture(self, shot) -> None:
        """A picture taken (:class:`twin.camera.capture.CaptureResult`): its saved PNG and
        the contour it gave, in the belt's frame on a conveyor (where the part rode)."""
        if shot.image is None:
            return
        try:
            png = Path(shot.image).read_bytes()
        except OSError:
            return  # (the picture's own record is the PNG; nothing to show without it)
        contour = None
        if shot.contour_m is not None and len(shot.contour_m) >= 3:
            contour = np.asarray(shot.contour_m, dtype=float)[:, :3].copy()
            axis = self._axis
            if axis.kind != "rail":
                contour -= shot.q7_m * np.asarray(axis.direction)
            contour = contour.tolist()
        self._later(item_frame(b"i", self._stamp(shot.time_s), png, contour))

    def path_grew(self, t_s: float, r_list: list) -> None:
        """The path's samples (``r_list``, in the path frame) since the last call."""
        n = len(r_list)
        if n <= self._path_sent:
            return
        step = max(1, (n - self._path_sent) // 2000)  # (a line, not every sample)
        # (the path's own tuples of floats as they are: a copy of each, 2000 of them,
        # took 4 ms of the loop's period when a part's path joined)
        points = r_list[self._path_sent : n : step]
        if (n - 1 - self._path_sent) % step:
            points.append(r_list[n - 1])
        self._path_sent = n
        self._later(item_frame(b"s", self._stamp(t_s), points))

    def _later(self, frame: bytes) -> None:
        """An item that must not be lost to a full pipe: now, or after what waits."""
        if not self.wall_clock:
            self._write_all(frame)
            return
        if self._pending or self._backlog:
            self._pump()
        if self._pending or self._backlog or not self._write(frame):
            if self._backlog_bytes + len(frame) > BACKLOG_BYTES:
                self.dropped += 1
                return
            self._backlog.append(frame)
            self._backlog_bytes += len(frame)

    def _write_all(self, frame: bytes) -> None:
        """``frame`` into the pipe whole, waiting for room (simulated time only)."""
        try:
            view = memoryview(frame)
            while view:
                view = view[os.write(self._fd, view) :]
        except OSError:  # (the process is gone: the recording has ended)
            self.dropped += 1
            return
        self.sent += 1

    def _write(self, frame: bytes) -> bool:
        """``frame`` into the pipe, without blocking; what it did not take is kept in
        :attr:`_pending` (a frame is never cut short). Returns whether it took any."""
        try:
            n = os.write(self._fd, frame)
        except BlockingIOError:
            return False
        except OSError:  # (the process is gone: the recording has ended)
            self._pending, self._backlog = b"", collections.deque()
            self.dropped += 1
            return False
        self.sent += 1
        if n < len(frame):
            self._pending = frame[n:]
        return True

    def _pump(self) -> None:
        """What waits, into the pipe as far as it takes it."""
        while self._pending:
            try:
                n = os.write(self._fd, self._pending)
            except (BlockingIOError, OSError):
                return
            self._pending = self._pending[n:]
        while self._backlog:
            frame = self._backlog.popleft()
            self._backlog_bytes -= len(frame)
            if not self._write(frame):
                self._backlog.appendleft(frame)
                self._backlog_bytes += len(frame)
                return
            if self._pending:
                return

    def _stamp(self, t_s: float, now: bool = False) -> int:
        """The time of ``t_s`` [s] in the recording [ns]: simulated, or on a wall clock
        the monotonic clock (``now``: read now; else the case's start plus ``t_s``)."""
        if not self.wall_clock:
            return round(t_s * 1e9)
        if self._start_ns is None:
            self._start_ns = time.monotonic_ns() - round(t_s * 1e9)
        if now:
            return time.monotonic_ns()
        return self._start_ns + round(t_s * 1e9)

    # --- the end ----------------------------------------------------------------------

    def close(self, timeout_s: float = 60.0) -> dict:
        """The recording finished (all sent written, the file closed); its figures for
        the summary."""
        if self._proc is not None:
            if self._proc.is_alive():
                os.set_blocking(self._fd, True)  # (the loop is over: now it may wait)
                with contextlib.suppress(OSError):  # (the process gone meanwhile)
                    for frame in (self._pending, *self._backlog, item_frame(b"x")):
                        view = memoryview(frame)
                        while view:
                            view = view[os.write(self._fd, view) :]
                self._pending, self._backlog = b"", collections.deque()
            self._end_process(timeout_s)
            while True:  # what it said: that it started, or why it did not, or broke off
                heard = self._hear(0.0)
                if heard is None:
                    break
                how, detail = heard
                self._said += 1
                if how == "error":
                    self.error = detail
                    logging.getLogger("twincell.recording").warning(
                        f"  the {self.case} case's recording broke off: {detail}"
                    )
            if not self._said and self.error is None:
                self.error = "the recording process ended without a word"
        out = {
            "file": self.path.name,
            "every_periods": self.every,
            "items": self.sent,
            "dropped": self.dropped,
            "size_bytes": self.path.stat().st_size if self.path.exists() else 0,
        }
        if self.error is not None:
            out["error"] = self.error
        return out

    def _hear(self, timeout_s: float) -> tuple[str, object] | None:
        """What the process said next (``("ok", port)`` or ``("error", why)``), within
        ``timeout_s``; None: nothing (more)."""
        try:
            if self._ready.poll(timeout_s):
                return self._ready.recv()
        except (EOFError, OSError):
            pass
        return None

    def _end_process(self, timeout_s: float) -> None:
        """The pipe closed (the process reads to its end, then finishes the file) and the
        process waited for, ended if it does not."""
        with contextlib.suppress(OSError):
            self._conn.close()
        self._proc.join(timeout_s)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(5.0)
        self._proc = None

    def __enter__(self) -> CaseRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
