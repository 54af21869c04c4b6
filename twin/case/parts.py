"""The scene's parts in a run: which one is in the cell, when each arrives, and the
pictures due (taken and planned by :class:`twin.camera.worker.CameraWorker`), as the case
loop meets them period by period."""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections.abc import Callable, Iterator
from pathlib import Path

from control.errors import TwincellError
from control.path import PathEnd
from twin.camera.capture import Capture
from twin.camera.worker import CameraWorker, ShotDone
from twin.files.scene import Scene
from twin.plants.base import Plant

__all__ = ["PartsInTheLoop"]


class PartsInTheLoop:
    """The scene's parts as they come: which one is in the cell (one at a time, each
    put in its place when it arrives), and the pictures due, each taken and planned by
    the :class:`CameraWorker`.

    With a real camera (``source``), nobody says when a part comes: the worker watches
    the source's frames (looked at every frame period of the run's clock) and plans
    each part that arrives; the twin shows its copy of the part where the camera saw
    it, and the scene's own parts stay out of the cell (their files still give each
    seen part's thickness and tool program, the k-th seen part the k-th part's, the
    last's beyond).

    Args:
        scene: The scene (with ``[vision]``, its parts are photographed; without it,
            they are only shown in the cell).
        plant: Which shows the part present; its ``wall_clock`` says whether the loop
            may wait for the worker.
        folder: Where the pictures go (None: not saved). case: Their prefix.
        source: A real camera or recording (``device:N``, ``file:...``); None or
            ``twin``: the twin's camera at the scene's times.
        config: The run's configuration K (seen parts are checked for reach in it).
        parts: With ``source``: watch for this many parts, then stop (None: until the
            source ends).
    """

    def __init__(
        self,
        scene: Scene,
        plant: Plant,
        folder: Path | None = None,
        case: str = "",
        source: str | None = None,
        config: tuple[int, int, int] = (0, 0, 0),
        parts: int | None = None,
    ) -> None:
        self.plant, self.scene = plant, scene
        self.watching = source not in (None, "twin")
        if self.watching and scene.vision is None:
            raise TwincellError(f"{scene.path}: a camera source needs the scene's [vision]")
        self.captures = (
            [Capture(scene, i) for i in range(len(scene.parts))]
            if scene.vision and not self.watching
            else []
        )
        self.arrivals = [] if self.watching else [p.arrive_s for p in scene.parts]
        self.present: int | None = 0 if self.arrivals and self.arrivals[0] <= 0.0 else None
        self.arrived_q7 = [scene.q7_start_m] * len(self.arrivals)  # q7 when each arrived
        self.in_flight: dict[int, tuple[int, float]] = {}  # job -> (part, picture's time)
        self.wait = not plant.wall_clock
        self.worker = None
        if self.captures or self.watching:
            self.worker = CameraWorker(
                scene, folder, case, source if self.watching else None, config, parts
            )
        cam = scene.camera
        self.look_dt_s = 1.0 / (cam.fps if cam is not None and cam.fps else 25.0)
        self.next_look_s = 0.0
        plant.show_part(self.present, scene.q7_start_m)

    @property
    def pending(self) -> bool:
        """Pictures still to be taken or planned (their paths are still to come); with
        a camera source, until it has ended."""
        if self.watching and not self.worker.ended:
            return True
        return bool(self.captures or self.in_flight or self.worker and self.worker.receiving)

    def take_events(self) -> list[tuple[str, float, str]]:
        """What the camera saw since the last call: (kind, time [s], detail) each."""
        if self.worker is None or not self.worker.events:
            return []
        out, self.worker.events = self.worker.events, []
        return out

    def accept(self, done: ShotDone) -> None:
        """``done``'s path has joined the program device's: a seen part's twin copy goes
        into the cell, where the camera saw it (on a conveyor it rides from there)."""
        seen = done.shot.seen
        if seen is None:
            return
        colour = self.scene.parts[min(done.shot.part_index, len(self.scene.parts) - 1)].part.colour
        index = self.plant.add_part(seen.mesh, colour)
        self.present = index
        self.plant.show_part(index, done.shot.q7_m)

    @property
    def waiting_since_s(self) -> float | None:
        """The time of the oldest picture whose path has not joined yet, taken or still
        to be taken (None: none): a segment the scene gives for that time or later must
        wait behind it, the path's order being the order things arrived in (and it is
        sampled from the end that picture's path gives the path, never a guessed one)."""
        times = [t for _, t in self.in_flight.values()]
        if self.captures:
            times.append(self.captures[0].time_s)
        return min(times) if times else None

    @property
    def last_capture_s(self) -> float | None:
        return self.captures[-1].time_s if self.captures else None

    def quiet_until_s(self, t_s: float) -> float:
        """After :meth:`arrive` and :meth:`due` at ``t_s``: the time before which they
        have nothing to do (no part arrives, no picture is due, none is in flight, no
        camera watched); -inf when that is now."""
        if self.watching or self.in_flight:
            return -math.inf
        nxt = math.inf
        if len(self.arrivals) > 1 or self.present is None:
            k = bisect.bisect_right(self.arrivals, t_s + 1e-12)
            if k < len(self.arrivals):
                nxt = self.arrivals[k] - 1e-12
        if self.captures:
            nxt = min(nxt, self.captures[0].time_s - 1e-12)
        return nxt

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
        ``path_end()`` as it was when asked (attach them before asking for the next).
        With a camera source: the frames up to ``t_s`` are looked at, each frame period."""
        if self.watching:
            yield from self._watch(t_s, q, q7_m, path_end)
            return
        while self.captures and t_s >= self.captures[0].time_s - 1e-12:
            cap = self.captures.pop(0)
            present_q7 = self.arrived_q7[self.present] if self.present is not None else None
            job = self.worker.shoot(cap.index, t_s, q, q7_m, self.present, present_q7, path_end())
            self.in_flight[job] = (cap.index, t_s)
            if self.wait:
                yield self._finished(self.worker.read(wait=True))
        if not self.wait and self.in_flight:
            done = self.worker.read(wait=False, spare=self.plant.spare_s)
            if done is not None:
                yield self._finished(done)

    def _watch(
        self, t_s: float, q: list[float], q7_m: float, path_end: Callable[[], PathEnd]
    ) -> Iterator[ShotDone]:
        worker = self.worker
        if not worker.ended and t_s >= self.next_look_s - 1e-12:
            seq = worker.look(t_s, q, q7_m, path_end())
            while self.next_look_s <= t_s + 1e-12:
                self.next_look_s += self.look_dt_s
            if self.wait:  # simulated time: the frames of this instant, seen now
                while (done := worker.read(wait=True, look=seq)) is not None:
                    yield self._finished(done)
                return
        if not self.wait:
            done = worker.read(wait=False, spare=self.plant.spare_s)
            if done is not None:
                yield self._finished(done)

    def _finished(self, done: ShotDone) -> ShotDone:
        if done.shot.seen is not None:  # where it was seen is where it arrived
            self.in_flight.pop(done.job, None)
            return dataclasses.replace(
                done, shot=dataclasses.replace(done.shot, q7_arrive_m=done.shot.q7_m)
            )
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
