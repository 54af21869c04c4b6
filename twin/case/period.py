"""A case's periods: the loop over them until the path's end or a stop, each
period's events, and the planned case's planning between periods:
:class:`twin.case.loop._CaseLoop`'s part."""

from __future__ import annotations

import json
from collections.abc import Callable

from control.events import Event, EventDetector
from control.period import GUARD, P_J, P_M, P_Q, P_Q7_REF, P_S, P_SW, P_V7, STOP, ControlPeriod
from control.stream_core import DONE, DRY
from twin.signals import FLAG

__all__ = []


_EVENTFUL = ~(DRY | DONE)  # a period's bits when it has events (or stops)


class _Periods:
    """_CaseLoop's part: see its module."""

    def emit(self, e: Event) -> None:
        self.result.events.append(e)
        if self.ev_out is not None:
            self.ev_out.write(json.dumps({"case": self.case, **e.as_dict()}) + "\n")
            self.ev_out.flush()
        if self.recording is not None:
            said = e.as_dict()
            self.recording.event(said["time_s"], said)

    def events(self, t_s: float, bits: int, cells: list[float]) -> str | None:
        """The period's events (``bits``, ``cells``: :meth:`ControlPeriod.step`'s);
        returns why the motion must end here (the boundary, or an event the plant ends
        on)."""
        if bits & STOP:
            s_m = cells[P_S]
            e = EventDetector.boundary(t_s, f"out of reach at s = {s_m:.4f} m; emergency stop")
            self.emit(e)
            return e.detail
        ending = None
        for e in self.period.events(bits, t_s, cells):
            self.emit(e)
            if ending is None and e.kind in self.plant.ends_on:
                ending = f"{e.kind} of q{e.joint} at {t_s:.3f} s: this plant stops there"
        return ending

    def _loop(self, progress: Callable[[float], None] | None) -> str | None:
        """The periods; returns why the motion ended (None: the path's end)."""
        r, plant, dt = self.result, self.plant, self.scene.control.dt_s
        q7_meas = q7_ref = self.scene.q7_start_m
        self.period = period = ControlPeriod(self.pd, self.start(q7_meas), self.detector)
        if self.planner is not None:
            self.planner.begin(period)
            self._foreseen()
        record = self.recorder.record
        upkeep = self.upkeep
        path_grew = self.recording.path_grew if self.recording is not None else None
        k = 0
        flag = FLAG
        while True:
            if flag.signum is not None:  # (a signal: the case ends here, in plain Python)
                flag.check()
            t = k * dt
            if self.pending:
                self.admit(t)
            # the sensors first: a picture taken now shows the belt where they read it
            q_act, q7_meas = plant.measure()
            self.take_pictures(t, q_act, q7_meas)
            if path_grew is not None:
                path_grew(t, self.path.r_list)
            if upkeep is None:
                bits = period.step(t, q7_meas, q7_ref)
            else:  # (in real time: the path's upkeep when the period has the time)
                bits = upkeep.step(period, t, q7_meas, q7_ref)
            cells = period.per.tolist()
            if bits & STOP:
                period.stopped(q7_ref)  # (raises for a singular first pose)
            r.periods, r.duration_s, r.s_reached_m = k + 1, t, cells[P_S]
            if q7_meas < r.q7_min_m:
                r.q7_min_m = q7_meas
            if q7_meas > r.q7_max_m:
                r.q7_max_m = q7_meas
            ending = self.events(t, bits, cells) if bits & _EVENTFUL else None
            r.dry_periods += bits & DRY
            r.switch_periods += cells[P_SW] > 0.5
            record(cells, q_act)
            if self._unlogged and cells[P_S] >= self._unlogged[0][0][2]:
                row, shot = self._unlogged.pop(0)  # its contour is done
                self.parts_log.part(shot, row[9])
            if ending is not None and not bits & STOP:  # an event this plant ends on
                self.emit(Event("safe_stop", t, None, ending))
            if ending is not None or t > self.t_max:
                r.stopped_at_s = t
                return ending or "the time limit"
            if bits & DONE:
                r.completed = True
                return None
            if progress is not None and k % 500 == 0:
                progress(cells[P_S] / r.path_length_m)
            plant.actuate(tuple(cells[P_Q : P_Q + 6]), q7_ref, cells[P_V7])
            if plant.stop_reason is not None:
                self.emit(Event("safe_stop", t, None, plant.stop_reason))
                r.stopped_at_s = t
                return plant.stop_reason
            q7_ref = cells[P_Q7_REF]
            r.q7.add(q7_ref, cells[P_M], cells[P_J : P_J + 4], cells[P_V7], q7_meas)
            if self._slide_m_s2 is not None:
                self._part_slides(t)
            if self.planner is not None:
                self._plan(t, bits, cells, q7_ref)
            k += 1

    def _plan(self, t_s: float, bits: int, cells: list[float], q7_ref: float) -> None:
        """The planned case after its period: the guard's event when it took over, and a
        plan made anew where one is due (:class:`twin.case.q7_planning.CasePlanner`)."""
        r = self.result
        if bits & GUARD:
            self.emit(
                Event(
                    "q7_guard",
                    t_s,
                    None,
                    f"margin {cells[P_M]:+.4f} over its threshold under the plan at "
                    f"s = {cells[P_S]:.4f} m: the relay drives q7 until the next plan",
                )
            )
        if self.period.guarded:
            r.guard_periods += 1
        self.planner.after(
            self.period, t_s, cells[P_S], q7_ref, cells[P_V7], cells[P_SW] > 0.5, bool(bits & GUARD)
        )
        self._foreseen()

    def _foreseen(self) -> None:
        """A ``plan_predicts`` event for each event a new plan still meets: its kind and
        joint, where the plan expects it (``at_s``), and the q7 speed that would have
        avoided it (:class:`twin.case.q7_planning.Predicted`)."""
        v7 = self.scene.control.v7_m_s
        for t_s, at_s, p in self.planner.take_foreseen():
            e = p.event
            v = p.avoided_at_m_s
            if v is not None:
                speed = f"q7 at {v:.4g} m/s ({v / v7:.3g} x v7) avoids it"
            else:
                speed = f"no q7 speed up to {p.tried_m_s:.4g} m/s avoids it"
            detail = (
                f"the plan meets {e.kind}"
                + (f" of q{e.joint}" if e.joint is not None else "")
                + f" at s = {e.s_m:.4f} m, in {at_s - t_s:.2f} s ({e.what}); {speed}"
            )
            self.emit(Event("plan_predicts", t_s, e.joint, detail, at_s=at_s, predicts=e.kind))
