"""The planned case's q7 planner in the loop (:mod:`control.q7_plan` is its math): when
the axis is planned anew, from where, over what, and the record of it.

A plan is made over the path the program device knows, from the tool's arc length to
the path's known end, timed by the program device's speed (its envelope where it has
one). It is made anew

- when the path grew (a segment joined, a camera's path): the old plan holds up to one of
  its stations ahead, and the new one goes on from that station's q7 and velocity (on the
  same grid), so q7's reference never steps;
- when the guard took over (a margin passed the plan's own, and the relay drives): at
  once, from where q7 is and how it moves (the plan knows the margin now, and may do
  better than the relay from there); where the guard takes over again within
  :data:`GUARD_HOLD_S` of such a plan (the model itself is off: a part not where it was
  seen), the relay drives until it lets go, and q7 is planned from where it left it.

The first plan, over the path known at the start, is made before the plant starts (so no
period is the relay's for want of a plan). In simulated time (the twin alone, the
kinematic stand-in) a plan is made between two periods, and the same scene gives the
same run. On a wall clock (lockstep) it is made in a process of its own, started with
the case, while the loop goes on (a plan takes tens to hundreds of milliseconds, a
period has 7.1; a thread of the loop's process would take the interpreter's lock from
the loop 5 ms at a time): the old plan holds up to a station far enough ahead for it,
and a plan that comes too late for its station is made again.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import multiprocessing
import os
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from control.events import EventSettings
from control.period import ControlPeriod
from control.q7_foresight import Foreseen, foreseen_events
from control.q7_plan import AxisLimits, PlanGrid, Q7Plan, plan_grid, plan_q7, stations
from control.q7_programme import PlanWork
from twin.lineage import end_with_parent
from twin.signals import blocked

__all__ = ["CasePlanner", "Predicted"]

FASTER = (2.0, 4.0, 8.0)
"""Where a plan meets an event, the axis planned again this many times faster (up to the
drive's own top speed) to tell whether a faster q7 would have avoided it."""
_SAME_S = 1.0  # a faster plan's event of the same kind within this of the plan's time [s]

_LEAD_S = 0.3  # on a wall clock: the least time ahead a plan starts (besides its making's)

GUARD_HOLD_S = 1.0
"""A guard that takes over again within this long [s] of the plan made for it keeps q7
until the relay lets go (no plan at once: the plan's model is wrong there)."""


@dataclass(frozen=True)
class _Ask:
    """What a plan is made from: the stretch's samples and speeds from the start on, the
    start (arc length, q7, velocity, the old plan's time there) and how much of the old
    plan it keeps."""

    rows: np.ndarray
    speed: np.ndarray
    s0: float
    q7_0: float
    v0: float
    t_off: float
    keep: int


@dataclass(frozen=True)
class _Model:
    """The arm, the axis and the plan's settings: what a plan is made with (plain data,
    for the planning process too)."""

    geom: object
    limits: object
    config: tuple[int, int, int]
    thresholds: object
    scheme: object
    axis: AxisLimits
    grid: PlanGrid
    cap: float
    reversal_m: float
    events: EventSettings
    nodes: int = 1000
    speed_top_m_s: float = math.inf  # the q7 drive's own top speed


@dataclass(frozen=True)
class Predicted:
    """An event a plan still meets (:class:`control.q7_foresight.Foreseen`) and the
    least q7 speed of :data:`FASTER`'s that would have avoided it [m/s] (None: none up
    to ``tried_m_s``)."""

    event: Foreseen
    avoided_at_m_s: float | None
    tried_m_s: float


_WORK = PlanWork()  # the programme's tables, kept (one plan at a time: the loop's, or
# the planning process's one worker)


def _make(model: _Model, ask: _Ask) -> tuple[Q7Plan, float, list[Predicted]]:
    """The plan of ``ask``, how long it took to make [s] (in the loop, or in the planning
    process), and the events it still meets (each tried again faster)."""
    t0 = time.perf_counter()
    new, met = _plan(model, ask)
    took = time.perf_counter() - t0
    return new, took, _faster(model, ask, met) if met else []


def _faster(model: _Model, ask: _Ask, met: list[Foreseen]) -> list[Predicted]:
    """Each event of ``met`` with the least of :data:`FASTER`'s speeds whose plan does
    not meet it (the same kind and joint within :data:`_SAME_S` of its time)."""
    v7 = model.axis.speed_m_s
    speeds = sorted({min(f * v7, model.speed_top_m_s) for f in FASTER} - {v7})
    avoided: dict[int, float] = {}
    for v in speeds:
        axis = dataclasses.replace(model.axis, speed_m_s=v)
        quick = dataclasses.replace(model, axis=axis, grid=plan_grid(axis, nodes=model.nodes))
        _, still = _plan(quick, ask)
        for i, e in enumerate(met):
            same = any(
                x.kind == e.kind and x.joint == e.joint and abs(x.t_s - e.t_s) <= _SAME_S
                for x in still
            )
            if not same and i not in avoided:
                avoided[i] = v
        if len(avoided) == len(met):
            break
    top = speeds[-1] if speeds else v7
    return [Predicted(e, avoided.get(i), top) for i, e in enumerate(met)]


def _plan(model: _Model, ask: _Ask) -> tuple[Q7Plan, list[Foreseen]]:
    """The plan of ``ask`` on ``model``'s axis and grid, and the events it meets."""
    s, idx, t = stations(ask.rows[:, 0], ask.speed, model.grid.tau_s)
    s[0] = ask.s0
    rows = ask.rows[idx]
    axis = model.axis
    new = plan_q7(
        model.geom,
        model.limits,
        model.config,
        model.thresholds,
        model.scheme,
        s,
        rows[:, 1:4],
        rows[:, 4:7],
        rows[:, 7:10],
        t + ask.t_off,
        float(np.clip(ask.q7_0, axis.q7_min_m, axis.q7_max_m)),
        axis,
        model.grid,
        v_start_m_s=ask.v0,
        cap=model.cap,
        reversal_m=model.reversal_m,
        events=model.events,
        work=_WORK,
    )
    met = foreseen_events(
        model.geom,
        model.limits,
        model.config,
        model.scheme,
        new,
        rows[:, 1:4],
        rows[:, 4:7],
        rows[:, 7:10],
        model.events,
    )
    return new, met


def _process_start(parent: int) -> None:
    """The planning process: below everything else of the cell (the loop, the devices,
    their emulators, the camera's worker): it plans ahead, on what time is left; killed
    when the case's process ``parent`` ends (twin.lineage: nothing of its own to keep)."""
    end_with_parent(parent, signal.SIGKILL)
    with contextlib.suppress(OSError):
        os.nice(19)


class CasePlanner:
    """The plans of one case (see the module).

    Args:
        scene: The scene (its control settings: the plan's grid and limits).
        config: K of the run.
        background: Make the plans in a process of their own (a wall-clock run).
    """

    def __init__(self, scene, config: tuple[int, int, int], background: bool = False) -> None:
        c, lim = scene.control, scene.limits
        self.scene, self.config = scene, config
        self.axis = AxisLimits(lim.lower[6], lim.upper[6], c.v7_m_s, c.q7_accel_m_s2)
        self.grid = plan_grid(self.axis, nodes=c.plan_nodes)
        self.model = _Model(
            scene.robot.geometry,
            scene.limits,
            config,
            c.thresholds,
            scene.axis,
            self.axis,
            self.grid,
            c.plan_cap,
            c.plan_reversal_m,
            scene.events,
            nodes=c.plan_nodes,
            speed_top_m_s=_top_speed(scene),
        )
        self.times_s: list[float] = []
        """The time each plan took to make [s] (wall clock)."""
        self.foreseen: list[tuple[float, float, Predicted]] = []
        """Each event a plan still meets, once: (the case's time it was foreseen [s], the
        time the plan expects it [s], it); the case takes the new ones
        (:meth:`take_foreseen`)."""
        self._told = 0
        self._revision = -1
        self._planned_at_s = -math.inf
        self._guard_at_once = False
        self._guard_planned = False  # (the last plan was made for the guard)
        self._pool: ProcessPoolExecutor | None = None
        self._job: tuple[Future, _Ask, Q7Plan | None, bool] | None = None
        self._first: tuple[_Ask, Q7Plan, float, list[Predicted]] | None = None
        if background:
            self._pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_process_start,
                initargs=(os.getpid(),),
            )
            # started, its kernels loaded, before the loop starts (the run's signals held
            # back here while it starts; the child ignores them itself: twin/cli/launch.py)
            with blocked():
                warmed = self._pool.submit(_warm, self.model)
            warmed.result()

    def after(
        self,
        period: ControlPeriod,
        t_s: float,
        s_m: float,
        q7_ref_m: float,
        v_now_m_s: float,
        switch_on: bool,
        guard_began: bool = False,
    ) -> None:
        """After the period at ``t_s`` (the tool at ``s_m``, q7's reference ``q7_ref_m``
        moving at ``v_now_m_s``, the relay's switch ``switch_on``; ``guard_began``: the
        guard took over in it): a plan that is ready installed, one asked for where due
        (each one's making time in :attr:`times_s`)."""
        if guard_began:  # (at once, unless the guard's own plan was just as wrong)
            again = self._guard_planned and t_s - self._planned_at_s <= GUARD_HOLD_S
            self._guard_at_once = not again
        if self._job is not None:
            fut, ask, old, guarded = self._job
            if not fut.done():
                return
            self._job = None
            new, took, met = fut.result()  # (its error raised in the loop)
            if guarded != period.guarded or (ask.keep and s_m >= ask.s0):
                self._revision = -1  # (too late for its station, or the guard took over)
            else:
                self._install(period, old, ask, new, took, v_now_m_s)
                self._foresee(new, met, t_s, s_m)
                return
        if not self._due(period, switch_on):
            return
        self._revision = period.pd.path.revision
        self._planned_at_s, self._guard_planned = t_s, period.guarded
        ask = self._ask(period.pd, period.planned, period.guarded, s_m, q7_ref_m, v_now_m_s)
        if self._pool is None:
            new, took, met = _make(self.model, ask)
            self._install(period, period.planned, ask, new, took, v_now_m_s)
            self._foresee(new, met, t_s, s_m)
            return
        fut = self._pool.submit(_make, self.model, ask)
        self._job = (fut, ask, period.planned, period.guarded)

    def first(self, pd, q7_ref_m: float) -> None:
        """The plan over the path the program device ``pd`` knows at the start, made
        before the plant starts (waited for on a wall clock too: the loop's clock has not
        started); :meth:`begin` gives it to the period."""
        self._revision = pd.path.revision
        self._planned_at_s, self._guard_planned = 0.0, False
        ask = self._ask(pd, None, False, 0.0, q7_ref_m, 0.0)
        if self._pool is None:
            new, took, met = _make(self.model, ask)
        else:
            new, took, met = self._pool.submit(_make, self.model, ask).result()
        self._first = (ask, new, took, met)

    def begin(self, period: ControlPeriod) -> None:
        """The first plan (:meth:`first`) given to the first period's (and no relay before
        it)."""
        if self._first is not None:
            ask, new, took, met = self._first
            self._first = None
            self._install(period, None, ask, new, took, 0.0)
            self._foresee(new, met, 0.0, 0.0)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def _due(self, period: ControlPeriod, switch_on: bool) -> bool:
        """Whether q7 is to be planned anew: the path grew since the last plan; or the
        guard took over (at once, unless it took over again soon after the plan made for
        it: then once the relay has let go)."""
        if period.guarded:
            return self._guard_at_once or not switch_on
        return period.pd.path.revision != self._revision

    def _ask(
        self, pd, old: Q7Plan | None, guarded: bool, s_m: float, q7_ref_m: float, v_m_s: float
    ) -> _Ask:
        """A plan's inputs from the program device ``pd`` and the plan q7 follows, ``old``
        (``guarded``: its guard drives), taken in the loop (the samples are copied: the
        path grows)."""
        samples, _, _, env = pd.prepare()
        # (from q7 as it is, and as it moves: under the guard at the relay's v7)
        s0, q7_0, v0, t_off, keep = s_m, q7_ref_m, v_m_s, 0.0, 0
        if old is not None and not guarded:
            ahead = int(np.searchsorted(old.s_m, s_m, side="right"))
            if self._pool is not None and ahead < len(old.s_m):  # (far enough for its making)
                lead = max(_LEAD_S, 3.0 * max(self.times_s[-3:], default=0.0))
                t_now = old.t_s[max(ahead - 1, 0)]
                while ahead < len(old.s_m) - 1 and old.t_s[ahead] - t_now < lead:
                    ahead += 1
            if ahead < len(old.s_m):  # (on from that station of the old plan)
                s0, q7_0, v0 = old.s_m[ahead], old.q7_m[ahead], old.v_m_s[ahead]
                t_off, keep = old.t_s[ahead], ahead
        first = int(np.searchsorted(samples[:, 0], s0, side="left"))
        first = max(0, min(first, len(samples) - 1))
        rows = samples[first:].copy()
        # the tool's speed: the program device's over its ramp from rest at the start,
        # below its envelope (the bends' and the arm's limits) where it has one
        speed = pd.ramp_speed(rows[:, 0])
        if len(env) == len(samples):
            speed = np.minimum(speed, env[first:])
        return _Ask(rows, speed, float(s0), float(q7_0), float(v0), float(t_off), keep)

    def _install(
        self,
        period: ControlPeriod,
        old: Q7Plan | None,
        ask: _Ask,
        new: Q7Plan,
        took: float,
        v: float,
    ) -> None:
        plan = old.then(ask.keep, new) if ask.keep and old is not None else new
        period.plan(plan, self.axis, self.scene.control.plan_guard_margin, v)
        self.times_s.append(took)

    def _foresee(self, plan: Q7Plan, met: list[Predicted], t_s: float, s_m: float) -> None:
        """The events ``plan`` (installed at the case's time ``t_s``, the tool at ``s_m``)
        still meets, each at the time the plan expects it; one already foreseen (the same
        kind and joint within a second of it) is not told again."""
        if not met:
            return
        t_here = float(np.interp(s_m, plan.s_m, plan.t_s))
        for p in met:
            at_s = t_s + p.event.t_s - t_here
            e = p.event
            told = any(
                x.event.kind == e.kind and x.event.joint == e.joint and abs(at - at_s) <= _SAME_S
                for _, at, x in self.foreseen
            )
            if not told:
                self.foreseen.append((t_s, at_s, p))

    def take_foreseen(self) -> list[tuple[float, float, Predicted]]:
        """The events foreseen since the last call (see :attr:`foreseen`)."""
        new = self.foreseen[self._told :]
        self._told = len(self.foreseen)
        return new


def _top_speed(scene) -> float:
    """The q7 drive's own top speed [m/s] (its file's; none known: no cap)."""
    drive = scene.twin.q7_drive if scene.twin is not None else None
    return drive.speed_max_m_s if drive is not None else math.inf


def _warm(model: _Model) -> None:
    """A plan of one station: the planning process's kernels loaded."""
    q7 = 0.5 * (model.axis.q7_min_m + model.axis.q7_max_m)
    row = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]])
    _make(model, _Ask(row, np.ones(1), 0.0, q7, 0.0, 0.0, 0))
