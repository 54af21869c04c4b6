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

import bisect
import contextlib
import dataclasses
import os
import pickle
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path

import cv2
import numpy as np

from control.errors import TwincellError
from control.path import PathEnd, PreparedSegment, Waypoints, prepare_segment
from twin.files.scene import Scene
from twin.plants.base import Plant
from vision.plan import plan_image, write_overlay
from vision.toolpath import ToolPathSettings

__all__ = ["CameraWorker", "Capture", "CaptureResult", "PartsInTheLoop", "ShotDone"]

_CHUNK_SAMPLES = 120  # path samples per message: under 16 KB, one write to the pipe
_READY_TIMEOUT_S = 120.0
_ANSWER_TIMEOUT_S = 300.0  # a picture planned in simulated time: seconds, not minutes


@dataclass(frozen=True)
class CaptureResult:
    """What one capture gave.

    Attributes:
        time_s: When the image was taken [s].
        q7_m: The axis position then [m].
        contour_points: Points of the part's contour found.
        segments: The tool path in the path frame, for the program device.
        image: Where the image was saved (None when not saved).
        part_index: Which of the scene's parts (0: the first).
        part_name: Its name.
        q7_arrive_m: The axis position when the part arrived [m].
        path_at_s: When its path joined the program device's [s] (the worker's time to
            it; the same period in simulated time).
    """

    time_s: float
    q7_m: float
    contour_points: int
    segments: list[Waypoints]
    image: Path | None
    part_index: int = 0
    part_name: str = ""
    q7_arrive_m: float = 0.0
    path_at_s: float | None = None

    def summary(self) -> dict[str, object]:
        return {
            "part": self.part_index + 1,
            "part_name": self.part_name,
            "q7_arrive_m": round(self.q7_arrive_m, 6),
            "time_s": round(self.time_s, 6),
            "path_at_s": None if self.path_at_s is None else round(self.path_at_s, 6),
            "q7_m": round(self.q7_m, 6),
            "contour_points": self.contour_points,
            "spline_pieces": len(self.segments[1].r) - 1,
            "image": self.image.name if self.image else None,
        }


class Capture:
    """Takes the scene's picture and plans its path.

    Args:
        scene: A scene with ``[vision]``, ``[camera]`` and ``[part]``.
        index: Which of the scene's parts (0: the first); it is photographed
            ``[vision] capture_s`` after its arrival.
    """

    def __init__(self, scene: Scene, index: int = 0) -> None:
        if scene.vision is None or scene.camera is None or not scene.parts:
            raise TwincellError(
                f"{scene.path}: a camera-made path needs [vision], [camera], [part]"
            )
        v = scene.vision
        placed = scene.parts[index]
        self.scene = scene
        self.index = index
        self.time_s = placed.arrive_s + v.capture_s
        self.settings = dataclasses.replace(
            ToolPathSettings(
                offset_m=v.offset_m,
                pieces=v.pieces,
                tilt_deg=v.tilt_deg,
                height_m=v.height_m,
                approach_m=v.approach_m,
                b_mode=v.b_mode,
                b_azimuth_deg=v.b_azimuth_deg,
                start_near_m=v.start_near_m,
            ),
            **dict(placed.tool),  # the part's own program, where it has one
        )
        self.camera = scene.camera.model()
        self.z_top_m = placed.position_m[2] + placed.part.thickness_m
        # one part: "held_camera.png"; several: "held_part2_camera.png"
        self.tag = "" if len(scene.parts) == 1 else f"_part{index + 1}"

    def take(
        self, image: np.ndarray, t_s: float, q7_m: float, folder: Path | None, tag: str
    ) -> CaptureResult:
        """Plan the path from ``image`` (BGR) taken at ``t_s`` with the axis at ``q7_m``."""
        contour_px, _, cell_segments = plan_image(image, self.camera, self.z_top_m, self.settings)
        axis = self.scene.axis
        # The camera sees the cell frame (the base frame at q7 = 0); on a conveyor, the
        # base frame itself, with the part ridden along by q7.
        q7_seen = q7_m if axis.kind == "conveyor" else 0.0
        segments = [
            Waypoints(axis.to_path(w.r, q7_seen), axis.rotate_to_path(w.a),
                      axis.rotate_to_path(w.b), w.label)
            for w in cell_segments
        ]
        saved = None
        if folder is not None:
            saved = folder / f"{tag}{self.tag}_camera.png"
            cv2.imwrite(str(saved), image)
            write_overlay(
                folder / f"{tag}{self.tag}_camera_overlay.png",
                image,
                self.camera,
                contour_px,
                cell_segments,
            )
        name = self.scene.parts[self.index].part.name
        return CaptureResult(t_s, q7_m, len(contour_px), segments, saved, self.index, name)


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
    heads = [dataclasses.replace(p, s=[], r=[], a=[], b=[]) for p in prepared]
    conn.send(("head", job, shot, heads))
    for i, p in enumerate(prepared):
        for k in range(0, len(p.s), _CHUNK_SAMPLES):
            sl = slice(k, k + _CHUNK_SAMPLES)
            conn.send(("part", job, i, p.s[sl], p.r[sl], p.a[sl], p.b[sl]))
    conn.send(("done", job))


def serve(requests: Connection, conn: Connection) -> None:
    """The worker process (:mod:`twin.runs.camera_worker`): the scene, the folder and the
    case first, then a cell of its own to render the twin's camera, the scene's
    captures; answers requests until it gets None (or the pipe closes)."""
    from twin.sim.cell import Cell

    scene, folder, case = requests.recv()

    captures = [Capture(scene, i) for i in range(len(scene.parts))]
    with Cell(scene, scene.twin) as cell:
        conn.send(("ready",))
        last: dict[int, CaptureResult] = {}
        while (req := _next(requests)) is not None:
            try:
                if isinstance(req, _Shot):
                    cell.reset(req.q, req.q7_m)
                    cell.show_part(req.present, req.present_q7_m)
                    image = cell.render()[:, :, ::-1].copy()
                    shot = captures[req.capture].take(image, req.t_s, req.q7_m, folder, case)
                    last[req.job] = shot
                else:
                    shot = last[req.job]
                _send_done(conn, req.job, shot, _prepared(req.end, shot.segments))
            except Exception as e:  # the loop raises it where it reads the answer
                conn.send(("error", req.job, f"{type(e).__name__}: {e}"))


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
    """

    def __init__(self, scene: Scene, folder: Path | None, case: str) -> None:
        if scene.twin is None:
            raise TwincellError(f"{scene.path}: the camera needs the twin's [drives] to render")
        # A fresh interpreter (python -m twin.runs.camera_worker), not a fork of this
        # process (real-time, its memory locked) nor multiprocessing's spawn (which runs
        # the caller's main script again); two pipes, whose writes of a message under 16
        # KB are whole when the loop reads them.
        to_worker_r, to_worker_w = os.pipe()
        from_worker_r, from_worker_w = os.pipe()
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "twin.runs.camera_worker", str(to_worker_r), str(from_worker_w)],
            pass_fds=(to_worker_r, from_worker_w),
            stdin=subprocess.DEVNULL,
        )
        os.close(to_worker_r)
        os.close(from_worker_w)
        self._out = Connection(to_worker_w, readable=False)
        self._conn = Connection(from_worker_r, writable=False)
        self._jobs = 0
        self._partial: dict[int, tuple] = {}
        self._send((scene, folder, case))
        deadline = time.monotonic() + _READY_TIMEOUT_S
        while not self._conn.poll(0.1):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise TwincellError(
                    f"the camera worker did not start (exit code {self._proc.returncode})"
                )
        self._conn.recv()

    def shoot(self, capture: int, t_s: float, q, q7_m: float, present, present_q7, end) -> int:
        """Ask for a picture of the cell in this state; returns the job's number."""
        self._jobs += 1
        self._send(_Shot(self._jobs, capture, t_s, tuple(q), q7_m, present, present_q7, end))
        return self._jobs

    def prepare_again(self, job: int, end: PathEnd) -> None:
        """Sample job ``job``'s segments again from the path's new ``end``."""
        self._send(_Prepare(job, end))

    def _send(self, req: object) -> None:
        try:
            self._out.send(req)
        except (BrokenPipeError, OSError) as e:
            raise TwincellError(f"the camera worker is gone ({e})") from e

    def read(self, wait: bool) -> ShotDone | None:
        """The next finished job: with ``wait``, read until one is complete; without, at
        most one message (None unless it completed a job)."""
        deadline = time.monotonic() + _ANSWER_TIMEOUT_S
        while True:
            if not wait and not self._conn.poll(0):
                return None
            if wait and not self._conn.poll(1.0):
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
            if done is not None or not wait:
                return done

    def _take(self, msg: tuple) -> ShotDone | None:
        kind, job = msg[0], msg[1]
        if kind == "error":
            raise TwincellError(f"the camera: {msg[2]}")
        if kind == "head":
            self._partial[job] = (msg[2], msg[3])
            return None
        shot, heads = self._partial[job]
        if kind == "part":
            i, s, r, a, b = msg[2:]
            h = heads[i]
            h.s.extend(s), h.r.extend(r), h.a.extend(a), h.b.extend(b)
            return None
        del self._partial[job]
        return ShotDone(job, shot, heads)

    def close(self) -> None:
        if self._proc.poll() is None:
            with contextlib.suppress(OSError):
                self._out.send(None)
            try:
                self._proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=5.0)
        self._out.close()
        self._conn.close()


class PartsInTheLoop:
    """The scene's parts as they come: which one is in the cell (one at a time, each
    put in its place when it arrives), and the pictures due, each taken and planned by
    the :class:`CameraWorker`.

    Args:
        scene: The scene (with ``[vision]``, its parts are photographed; without it,
            they are only shown in the cell).
        plant: Which shows the part present; its ``wall_clock`` says whether the loop
            may wait for the worker.
        folder: Where the pictures go (None: not saved). case: Their prefix.
    """

    def __init__(self, scene: Scene, plant: Plant, folder: Path | None = None, case: str = "") -> None:
        self.plant = plant
        self.captures = (
            [Capture(scene, i) for i in range(len(scene.parts))] if scene.vision else []
        )
        self.arrivals = [p.arrive_s for p in scene.parts]
        self.present: int | None = 0 if self.arrivals and self.arrivals[0] <= 0.0 else None
        self.arrived_q7 = [scene.q7_start_m] * len(self.arrivals)  # q7 when each arrived
        self.in_flight: dict[int, tuple[int, float]] = {}  # job -> (part, picture's time)
        self.wait = not plant.wall_clock
        self.worker = CameraWorker(scene, folder, case) if self.captures else None
        plant.show_part(self.present, scene.q7_start_m)

    @property
    def pending(self) -> bool:
        """Pictures still to be taken or planned (their paths are still to come)."""
        return bool(self.captures or self.in_flight)

    @property
    def waiting_since_s(self) -> float | None:
        """The time of the oldest picture whose path has not come yet (None: none): a
        segment the scene gives for later must wait behind it, the path's order being
        the order things arrived in."""
        return min((t for _, t in self.in_flight.values()), default=None)

    @property
    def last_capture_s(self) -> float | None:
        return self.captures[-1].time_s if self.captures else None

    def arrive(self, t_s: float, q7_m: float) -> None:
        """At ``t_s`` the next part arrives (the last leaves) when its time has come."""
        if len(self.arrivals) <= 1 and self.present is not None:
            return
        now = bisect.bisect_right(self.arrivals, t_s + 1e-12) - 1
        if now >= 0 and now != self.present:
            self.present = now
            self.arrived_q7[now] = q7_m
            self.plant.show_part(now, q7_m)

    def due(
        self, t_s: float, q: list[float], q7_m: float, path_end: Callable[[], PathEnd]
    ) -> Iterator[ShotDone]:
        """The pictures due by ``t_s`` are asked for (the cell as it is now: joints ``q``,
        the axis at ``q7_m``), and the finished ones given, their segments sampled from
        ``path_end()`` as it was when asked (attach them before asking for the next)."""
        while self.captures and t_s >= self.captures[0].time_s - 1e-12:
            cap = self.captures.pop(0)
            present_q7 = self.arrived_q7[self.present] if self.present is not None else None
            job = self.worker.shoot(
                cap.index, t_s, q, q7_m, self.present, present_q7, path_end()
            )
            self.in_flight[job] = (cap.index, t_s)
            if self.wait:
                yield self._finished(self.worker.read(wait=True))
        if not self.wait and self.in_flight:
            done = self.worker.read(wait=False)
            if done is not None:
                yield self._finished(done)

    def _finished(self, done: ShotDone) -> ShotDone:
        index, _ = self.in_flight.pop(done.job)
        shot = dataclasses.replace(done.shot, q7_arrive_m=self.arrived_q7[index])
        return dataclasses.replace(done, shot=shot)

    def again(self, done: ShotDone, end: PathEnd) -> None:
        """``done`` came for an end of the path that has moved on: sample it again (it
        comes back from a later :meth:`due`)."""
        self.in_flight[done.job] = (done.shot.part_index, done.shot.time_s)
        self.worker.prepare_again(done.job, end)

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
            self.worker = None
