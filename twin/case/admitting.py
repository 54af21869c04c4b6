"""What a case admits as it runs: the scene's segments as they arrive (sampled in a
thread on a wall clock), and the pictures due (taken, planned, checked against the
drawing, the part's accuracy judged): :class:`twin.case.loop._CaseLoop`'s part."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from control.errors import TwincellError
from control.events import Event
from twin.camera.against_drawing import drawing_in_cell
from twin.case.accuracy import ContourAccuracy
from twin.case.segments import SegmentError


class _Admitting:
    """_CaseLoop's part: see its module."""

    def admit(self, t_s: float, threaded: bool = True) -> None:
        """Append the segments that have arrived by ``t_s`` (those later than a picture
        whose path is still in the worker wait for it); finish the path after the last
        (unless a camera's path is still to come). On a wall clock (and ``threaded``) a
        segment is sampled in :attr:`segments`' thread, from before it arrives, and
        joins when ready."""
        if not self.pending or t_s < self._admit_from_s or self._held:
            return  # (a picture held for a period with the time comes first)
        # a picture's path, due before what follows: what follows is sampled from the
        # end that path gives, once it has joined
        waiting = self.parts.waiting_since_s
        while self.pending:
            seg = self.pending[0]
            arrived = seg.arrive_s <= t_s + 1e-12
            if not arrived and self.segments is None:  # nothing to do before it arrives
                self._admit_from_s = seg.arrive_s - 1e-12
                break
            if waiting is not None and seg.arrive_s >= waiting - 1e-12:
                break
            try:
                if not self._admit_one(seg, arrived, threaded):
                    break
            except TwincellError as e:
                raise SegmentError(self._segment_name(seg), e) from e
            self.pending.pop(0)
            self._left_part = False
            if not self.pending and not self.parts.pending:
                self.path.finish()

    def _admit_one(self, seg, arrived: bool, threaded: bool) -> bool:
        """``seg`` joined the path, if it has arrived and (on a wall clock) its samples
        are ready; returns whether it joined."""
        end_r = self.path.end().r if arrived and self._left_part else None
        if end_r is not None:
            # the part before was left (its path not run): a segment that only brings the
            # tool back where it already is joins as nothing (elsewhere it is an error)
            there = np.linalg.norm(np.asarray(seg.waypoints.r) - end_r, axis=1) < 1e-9
            if there.all():
                return True
        sampled = self._sampled.get(id(seg))
        if sampled is not None and self.path.end_key == (
            sampled.start.segments,
            sampled.start.length_m,
        ):
            if arrived:
                self.path.attach(sampled)  # (the same as sampled now: the same end)
            return arrived
        if self.segments is None or not threaded:
            if arrived:
                self.path.append(seg.waypoints)
            return arrived
        prepared = self.segments.ready(self.path.end(), seg.waypoints)
        if prepared is None or not arrived:
            return False  # (the next period asks again: the same job, or the end moved)
        self.path.attach(prepared)
        return True

    def _part_in_cell(self) -> tuple[int, float] | None:
        """The scene's part in the cell now: (its index, q7 when it arrived [m])."""
        present = self.parts.present
        if present is None or present >= len(self.scene.parts):
            return None  # (none, or one a real camera saw: not the scene's)
        return present, self.parts.arrived_q7[present]

    def _segment_name(self, seg) -> str:
        """The scene's segment in words: its number, its points' labels, its time."""
        index = next(i for i, s in enumerate(self.scene.segments) if s is seg)
        labels = ", ".join(repr(x) for x in seg.waypoints.label if x) or "unlabelled"
        return f"segment {index + 1} of the scene ({labels}, due at {seg.arrive_s:g} s)"

    def take_pictures(self, t_s: float, q: list[float], q7_m: float) -> None:
        """The parts that arrive by ``t_s``, the pictures due (of the cell as it is: the
        joints at ``q``, the axis at ``q7_m``), and the paths that are ready, appended."""
        if t_s < self.quiet_until_s:
            return
        self.parts.arrive(t_s, q7_m)
        r, c = self.result, self.scene.control
        for done in self._joinable(self.parts.due(t_s, q, q7_m, self.path.end)):
            for kind, at_s, detail in self.parts.take_events():
                self.emit(Event(kind, at_s, None, detail))
            end = self.path.end()
            start = done.prepared[0].start
            if (start.segments, start.length_m) != (end.segments, end.length_m):
                self.parts.again(done, end)  # the path grew meanwhile
                continue
            shot = dataclasses.replace(done.shot, path_at_s=t_s)
            if shot.mismatch and not self._mismatch(shot):
                self._left_part = True
                r.captures.append(shot)  # (the part is left: its path not run)
                if self.recording is not None:
                    self.recording.picture(shot)
                self.parts.accept(done)
                if self.parts_log is not None:
                    self.parts_log.part(shot, None, contour_done=False)
                if not self.pending and not self.parts.pending:
                    self.path.finish()
                continue
            approach, contour, ret = done.prepared
            self._left_part = False
            self.path.attach(approach)
            s0 = self.path.length_m
            self.path.attach(contour)
            row = [shot.part_index, s0, self.path.length_m, 0.0, 0.0, 0, 0.0, 0.0, 0]
            row.append(self._accuracy(shot))
            r.contours.append(row)
            if self.parts_log is not None and shot.inspection is not None:
                self._unlogged.append((row, shot))
            self.path.attach(ret)
            if not self.pending and not self.parts.pending:
                self.path.finish()
            r.captures.append(shot)
            if self.recording is not None:
                self.recording.picture(shot)
            for said in shot.narrow:  # what the vision could not resolve, in the record
                detail = f"part {shot.part_index + 1}: {said}"
                self.emit(Event("narrow_feature", shot.time_s, None, detail))
            self.parts.accept(done)
            r.path_length_m = self.path.length_m
            self.t_max = max(self.t_max, t_s + 1.5 * r.path_length_m / c.tool_speed_m_s + 10.0)
        for kind, at_s, detail in self.parts.take_events():
            self.emit(Event(kind, at_s, None, detail))
        if self.parts.watching:
            if self.parts.pending:  # no time limit while the camera still watches
                self.t_max = max(self.t_max, t_s + 10.0)
            elif not self.pending and not self.path.finished:
                self.path.finish()  # the source has ended: nothing more comes
        self.quiet_until_s = -math.inf if self._held else self.parts.quiet_until_s(t_s)

    def _joinable(self, found):
        """The finished pictures to join to the path now. In simulated time each as it
        comes (the next is sampled from the end it makes); in real time, in order, each
        once the period has the time its join costs (:meth:`UpkeepBudget.allows`: at most
        a few periods' wait; the scene's segments after it wait too, :meth:`admit`)."""
        if self.upkeep is None:
            yield from found
            return
        self._held.extend(found)
        while self._held and self.upkeep.allows("join"):
            t0 = time.thread_time()
            yield self._held.pop(0)
            self.upkeep.done("join", time.thread_time() - t0)  # (its cost: the loop's body)

    def _mismatch(self, shot) -> bool:
        """A part out of its drawing's tolerance: the event; whether its path is run all
        the same (the part's ``on_mismatch``)."""
        ins = shot.inspection
        check = self.scene.parts[shot.part_index].check
        run = check is not None and check.on_mismatch == "run"
        tol = ins["tolerance_mm"]
        detail = (
            f"part {shot.part_index + 1} ({shot.part_name}) does not match its drawing "
            f"{ins['drawing']['file']}: " + "; ".join(ins["findings"]) + ", outside "
            f"+-{tol / 2:g} mm ({ins['mode']}); "
            + ("its path is run all the same (on_mismatch = run)" if run else "left, not run")
        )
        self.emit(Event("part_mismatch", shot.time_s, None, detail))
        return run

    def _accuracy(self, shot) -> ContourAccuracy | None:
        """The end-to-end figures' gatherer of a part's contour: against the scene's part
        where the twin's camera saw it (its outline known), else against the contour
        seen; None without a contour in metres."""
        if shot.contour_m is None or len(shot.contour_m) < 3:
            return None
        axis = self.scene.axis
        conveyor = axis.kind == "conveyor"
        q7_frame = shot.q7_arrive_m if conveyor else 0.0
        # the contour as it lay when the part arrived (on a belt it rode on since)
        found = np.asarray(shot.contour_m, dtype=float)
        if conveyor:
            found = found - (shot.q7_m - q7_frame) * np.asarray(axis.direction)
        true = None
        if not self.parts.watching and shot.seen is None:
            placed = self.scene.parts[shot.part_index]
            c, s_ = math.cos(placed.yaw_rad), math.sin(placed.yaw_rad)
            xy = np.asarray(placed.part.outline_m, dtype=float)
            true = xy @ np.array([[c, s_], [-s_, c]]) + np.asarray(placed.position_m[:2])
        drawing = None
        check = self.scene.parts[shot.part_index].check
        if shot.inspection is not None and check is not None:
            drawing = drawing_in_cell(check, shot.inspection["pose"])
            if conveyor:
                drawing = drawing - (shot.q7_m - q7_frame) * np.asarray(axis.direction)[:2]
        return ContourAccuracy(
            axis,
            q7_frame,
            true,
            found[:, :2],
            shot.z_top_m,
            shot.offset_m,
            shot.height_m,
            drawing,
        )

    def _part_slides(self, t_s: float) -> None:
        """The event when the belt's acceleration passes what the part's friction on it
        holds (once each time it does, while a part is on the belt)."""
        a = self.result.q7.belt_accel_m_s2
        over = abs(a) > self._slide_m_s2
        if over and not self._sliding and self.parts.present is not None:
            detail = (
                f"the belt accelerates at {a:+.2f} m/s^2, more than the part's friction on it "
                f"holds ({self._slide_m_s2:.2f} m/s^2): part {self.parts.present + 1} slides"
            )
            self.emit(Event("part_slides", t_s, None, detail))
        self._sliding = over
