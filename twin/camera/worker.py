"""The camera in the loop: the parts arrive in the cell one after another, and at each
one's capture time the cell's camera takes an image of it, the vision pipeline turns it
into a tool path, and the program device gets that path then, not before (trajectories
unknown in advance).

None of it runs in the control loop: a worker process of its own (:class:`CameraWorker`)
renders the twin's camera from the state the loop hands it, runs the vision and samples
the path's segments from the path's end then (:func:`control.path.prepare_segment`); the
loop attaches what comes back. In a twin run (simulated time) the loop waits for the
worker, so a run is the same whatever the machine; in lockstep (wall-clock time) it never
waits: the worker's answer comes in small messages, at most one read a period, and the
path grows when all of it is there (the tool waits at the path's end meanwhile)."""

from __future__ import annotations

import dataclasses
import os
import pickle
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from control.path import PathEnd, PreparedSegment, Waypoints, prepare_segment
from control.stream_core import N_SAMPLE
from twin.camera.against_drawing import samples_of
from twin.camera.capture import Capture, CaptureResult
from twin.camera.watch import Look, SeenParts, Watcher
from twin.files.scene import Scene
from twin.signals import FLAG

__all__ = ["CameraWorker", "ShotDone"]

_CHUNK_SAMPLES = 120  # path samples per message: under 16 KB, one write to the pipe
_CHUNK_CONTOUR = 400  # contour points (x, y, z) per message: the same
_READY_TIMEOUT_S = 120.0
_ANSWER_TIMEOUT_S = 300.0  # a picture planned in simulated time: seconds, not minutes
_DRAIN = 8  # the most messages one read without waiting takes in (tens of us each)
_MESSAGE_S = 0.001  # the spare time a further message is read in (a slow machine's worst)
_CLOSED = object()  # the requests' sender is told to end


@dataclass(frozen=True)
class _Shot:
    """A picture to take: the cell's state when it is due, and the path's end then."""

    job: int
    capture: int  # which part's capture
    t_s: float
    q: tuple[float, ...]
    q7_m: float
    present: int | None
    present_q7_m: float | None
    end: PathEnd


@dataclass(frozen=True)
class _Prepare:
    """A job's segments to sample again, from a new end of the path."""

    job: int
    end: PathEnd


@dataclass(frozen=True)
class ShotDone:
    """A finished picture: what the capture gave, and its three segments (approach,
    contour, return) sampled from the path's end ``prepared[0].start``."""

    job: int
    shot: CaptureResult
    prepared: list[PreparedSegment]


def _prepared(end: PathEnd, segments: list[Waypoints]) -> list[PreparedSegment]:
    out = []
    for w in segments:
        seg = prepare_segment(end, w)
        out.append(seg)
        end = seg.end
    return out


def _send_done(conn, job: int, shot: CaptureResult, prepared: list[PreparedSegment]) -> None:
    """The answer in messages of at most :data:`_CHUNK_SAMPLES` samples each (each under
    the 16 KB that a pipe takes in one write: the loop never reads half a message)."""
    heads = [dataclasses.replace(p, s=[], r=[], a=[], b=[], kappa=[], rows=None) for p in prepared]
    contour = shot.contour_m
    conn.send(("head", job, dataclasses.replace(shot, contour_m=None), heads))
    if contour is not None:  # a camera's contour: a point a pixel, thousands
        for k in range(0, len(contour), _CHUNK_CONTOUR):
            conn.send(("contour", job, contour[k : k + _CHUNK_CONTOUR]))
    for i, p in enumerate(prepared):  # the samples' rows, the curvature their last column
        rows = np.column_stack([p.rows, p.kappa])
        for k in range(0, len(rows), _CHUNK_SAMPLES):
            conn.send(("part", job, i, rows[k : k + _CHUNK_SAMPLES]))
    conn.send(("done", job))


def serve(requests: Connection, conn: Connection) -> None:
    """The worker process (:mod:`twin.camera.process`): the scene, the folder, the
    case, the camera source (None: the twin's camera), the run's configuration and how
    many parts to watch for first; then a cell of its own to render the twin's camera;
    answers requests until it gets None (or the pipe closes)."""
    from twin.sim.cell import Cell

    scene, folder, case, source, config, parts = requests.recv()

    captures = [Capture(scene, i) for i in range(len(scene.parts))]
    for placed in scene.parts:  # (the drawings' lookups made before the first picture)
        if placed.check is not None:
            samples_of(placed.check)
    try:
        watcher = Watcher(scene, source, parts) if source is not None else None
    except TwincellError as e:
        conn.send(("error", 0, str(e)))
        return
    with Cell(scene, scene.twin) as cell:
        conn.send(("ready",))
        last: dict[int, CaptureResult] = {}

        def done(job: int, shot: CaptureResult, end: PathEnd) -> None:
            last[job] = shot
            _send_done(conn, job, shot, _prepared(end, shot.segments))

        seen = SeenParts(scene, config, captures, cell, folder, case, done)
        while (req := _next(requests)) is not None:
            job = getattr(req, "job", 0)
            try:
                if isinstance(req, Look):
                    for event in watcher.look(req.t_s):
                        job = seen.event(conn, event, req)
                    conn.send(("looked", req.seq, watcher.ended, watcher.frames))
                    continue
                if isinstance(req, _Shot):
                    cell.reset(req.q, req.q7_m)
                    cell.show_part(req.present, req.present_q7_m)
                    image = cell.render()[:, :, ::-1].copy()
                    shot = captures[req.capture].take(
                        image, req.t_s, req.q7_m, folder, case, q7_arrive_m=req.present_q7_m
                    )
                    last[req.job] = shot
                else:
                    shot = last[req.job]
                _send_done(conn, req.job, shot, _prepared(req.end, shot.segments))
            except Exception as e:  # the loop raises it where it reads the answer
                conn.send(("error", job, f"{type(e).__name__}: {e}"))


def _next(requests: Connection) -> object:
    try:
        return requests.recv()
    except EOFError:  # the loop's end of the pipe closed: the run is over
        return None


class CameraWorker:
    """The process that takes the pictures and plans their paths (see the module).

    Args:
        scene: The scene (pickled to the worker; its cell is built there).
        folder: Where the pictures and overlays are saved (None: not saved).
        case: The case's name, the pictures' prefix.
        source: A real camera or recording to watch (``device:N``, ``file:...``; None:
            the twin's camera at the scene's times).
        config: The run's configuration K (a seen part is checked for reach in it).
        parts: With ``source``: stop watching after this many parts (None: its end).
    """

    def __init__(
        self,
        scene: Scene,
        folder: Path | None,
        case: str,
        source: str | None = None,
        config: tuple[int, int, int] = (0, 0, 0),
        parts: int | None = None,
    ) -> None:
        if scene.twin is None:
            raise TwincellError(f"{scene.path}: the camera needs the twin's [drives] to render")
        # A fresh interpreter (python -m twin.camera.process), not a fork of this
        # process (real-time, its memory locked) nor multiprocessing's spawn (which runs
        # the caller's main script again); two pipes, whose writes of a message under 16
        # KB are whole when the loop reads them.
        to_worker_r, to_worker_w = os.pipe()
        from_worker_r, from_worker_w = os.pipe()
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "twin.camera.process", str(to_worker_r), str(from_worker_w)],
            pass_fds=(to_worker_r, from_worker_w),
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # (the terminal's Ctrl-C is the run's, not the worker's)
        )
        os.close(to_worker_r)
        os.close(from_worker_w)
        self._out = Connection(to_worker_w, readable=False)
        self._conn = Connection(from_worker_r, writable=False)
        # The requests go out from a thread of their own: a write to a full pipe (the
        # worker busy sending a path's many chunks, the loop reading a few a period)
        # would block the control loop; both sides writing at once would never end.
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._send_failed: str | None = None
        self._sender = threading.Thread(target=self._send_all, name="camera-requests", daemon=True)
        self._sender.start()
        self._jobs = 0
        self._partial: dict[int, tuple] = {}
        self.events: list[tuple[str, float, str]] = []  # (kind, time [s], detail), unread
        self.looked = 0  # the last look answered
        self.ended = False  # the source has no more frames (or enough parts came)
        self.frames = 0  # frames the worker has watched
        self._looks = 0
        self._send((scene, folder, case, source, tuple(config), parts))
        deadline = time.monotonic() + _READY_TIMEOUT_S
        while not self._conn.poll(0.1):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise TwincellError(
                    f"the camera worker did not start (exit code {self._proc.returncode})"
                )
        first = self._conn.recv()
        if first[0] == "error":
            self.close()
            raise TwincellError(f"the camera: {first[2]}")

    @property
    def receiving(self) -> bool:
        """An answer has begun to come and is not complete yet."""
        return bool(self._partial)

    def look(self, t_s: float, q, q7_m: float, end: PathEnd) -> int:
        """Ask the worker to watch the source's frames up to ``t_s``; returns the look's
        number (:attr:`looked` reaches it when it is answered)."""
        self._looks += 1
        self._send(Look(self._looks, t_s, tuple(q), q7_m, end))
        return self._looks

    def shoot(self, capture: int, t_s: float, q, q7_m: float, present, present_q7, end) -> int:
        """Ask for a picture of the cell in this state; returns the job's number."""
        self._jobs += 1
        self._send(_Shot(self._jobs, capture, t_s, tuple(q), q7_m, present, present_q7, end))
        return self._jobs

    def prepare_again(self, job: int, end: PathEnd) -> None:
        """Sample job ``job``'s segments again from the path's new ``end``."""
        self._send(_Prepare(job, end))

    def _send(self, req: object) -> None:
        """``req`` to the worker, without waiting for the pipe (see :meth:`_send_all`)."""
        if self._send_failed is not None:
            raise TwincellError(f"the camera worker is gone ({self._send_failed})")
        self._outbox.put(req)

    def _send_all(self) -> None:
        """The sender thread: the requests in order, until told to end or the pipe
        breaks (said by the next :meth:`_send`)."""
        while (req := self._outbox.get()) is not _CLOSED:
            try:
                self._out.send(req)
            except (BrokenPipeError, OSError) as e:
                self._send_failed = str(e) or type(e).__name__
                return

    def read(
        self, wait: bool, look: int | None = None, spare: Callable[[], float] | None = None
    ) -> ShotDone | None:
        """The next finished job: with ``wait``, read until one is complete (or, with
        ``look``, until that look is answered: None if no job completed first); without,
        what has come, up to :data:`_DRAIN` messages, and after the first only while
        ``spare()`` (the plant's :meth:`spare_s`) leaves :data:`_MESSAGE_S` for the next
        (None unless it completed a job)."""
        deadline = time.monotonic() + _ANSWER_TIMEOUT_S
        taken = 0
        while True:
            if look is not None and self.looked >= look:
                return None
            if not wait and (
                taken >= _DRAIN
                or (taken and spare is not None and spare() < _MESSAGE_S)
                or not self._conn.poll(0)
            ):
                return None
            if wait and not self._conn.poll(0.1):
                FLAG.check()  # (a signal while waiting for the worker: the case ends now)
                if self._proc.poll() is not None:
                    raise TwincellError(
                        f"the camera worker died (exit code {self._proc.returncode})"
                    )
                if time.monotonic() > deadline:
                    raise TwincellError(
                        f"the camera worker has not answered in {_ANSWER_TIMEOUT_S:.0f} s"
                    )
                continue
            try:
                msg = self._conn.recv()
            except (EOFError, OSError, pickle.UnpicklingError) as e:
                raise TwincellError(f"the camera worker is gone ({e})") from e
            done = self._take(msg)
            taken += 1
            if done is not None:
                return done

    def _take(self, msg: tuple) -> ShotDone | None:
        kind, job = msg[0], msg[1]
        if kind == "error":
            raise TwincellError(f"the camera: {msg[2]}")
        if kind == "event":
            self.events.append((msg[1], msg[2], msg[3]))
            return None
        if kind == "looked":
            self.looked, self.ended, self.frames = msg[1], msg[2], msg[3]
            return None
        if kind == "head":
            self._partial[job] = (msg[2], msg[3], [], [[] for _ in msg[3]])
            return None
        shot, heads, contour, rows = self._partial[job]
        if kind == "part":  # (a hundred samples: tens of microseconds)
            i, chunk = msg[2], msg[3]
            h = heads[i]
            rows[i].append(chunk[:, :N_SAMPLE])
            s, x, y, z, ax, ay, az, bx, by, bz, kappa = chunk.T.tolist()
            h.s.extend(s), h.kappa.extend(kappa)
            h.r.extend(zip(x, y, z, strict=True))
            h.a.extend(zip(ax, ay, az, strict=True))
            h.b.extend(zip(bx, by, bz, strict=True))
            return None
        if kind == "contour":
            contour.append(msg[2])
            return None
        del self._partial[job]
        if contour:
            shot = dataclasses.replace(shot, contour_m=np.concatenate(contour))
        heads = [
            dataclasses.replace(h, rows=np.concatenate(r) if r else None)
            for h, r in zip(heads, rows, strict=True)
        ]
        return ShotDone(job, shot, heads)

    def close(self) -> None:
        if self._proc.poll() is None:
            self._outbox.put(None)  # (the worker's end, after what is queued)
        self._outbox.put(_CLOSED)
        self._sender.join(timeout=5.0)
        if self._proc.poll() is None:
            try:
                self._proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=5.0)
        self._sender.join(timeout=5.0)  # (a write the killed worker left unread: broken now)
        self._out.close()
        self._conn.close()
