"""One control period's work in one compiled call: the program device's reference
(:mod:`control.stream_core`), the cycle's two solves, indicators and relay
(:func:`control.core.cycle_step`), the planned q7 where there is a plan
(:func:`control.q7_plan.plan_at`, the relay its guard) and the event detector's step
(:func:`control.core.events_step`), each the kernel its Python face runs.

The period's numbers land in :attr:`ControlPeriod.per`, laid out as the first
:data:`N_HEAD` cells of the run log's row (``t_s`` .. ``dry``, :data:`P_*`), so that a
run loop copies them into its row as they are.
"""

from __future__ import annotations

import math

import numpy as np
from numba import boolean as b1
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types

from control import core, ik_core
from control import stream_core as sc
from control.cycle import ControlCycle, CycleOutput
from control.events import Event, EventDetector
from control.program_device import ProgramDevice
from control.q7_plan import PLAN_EMPTY, AxisLimits, Q7Plan, plan_margin, plan_step

__all__ = ["GUARD", "UPKEEP_WAIT_MAX", "ControlPeriod"]

A, M = f8[:], f8[:, :]
R, RM = types.Array(f8, 1, "A", readonly=True), types.Array(f8, 2, "A", readonly=True)

# per: t [s], then the reference (s [m], r [m], a, b), q1..q6 [rad], q7 measured [m], the
# next q7 reference [m], its velocity [m/s], J1..J4, m, m+, the switch, dry (1.0 / 0.0)
P_T, P_S, P_R, P_A, P_B, P_Q, P_Q7, P_Q7_REF, P_V7, P_J, P_M, P_MP, P_SW, P_DRY = (
    0, 1, 2, 5, 8, 11, 17, 18, 19, 20, 24, 25, 26, 27,
)  # fmt: skip
N_HEAD = 28
# control_period's result: the PD's DRY and DONE bits, STOP (the cycle found no pose at
# the measured q7: the boundary, or a singular first pose), and the events that began
# (core.EV_*) shifted by EVENTS_SHIFT
STOP = 4
EVENTS_SHIFT = 3
GUARD = 1 << 40
"""A plan's guard took over this period: a margin crossed its threshold under the plan
(by more than the plan's guard margin beyond what the plan itself foresaw there); the
relay drives q7 until the next plan (:meth:`ControlPeriod.plan`)."""
UPKEEP_WAIT_MAX = 8
"""The most periods in a row a period's upkeep waits (:meth:`ControlPeriod.step`): 57 ms at
7.1 ms, in which the tool goes 1.4 mm at 25 mm/s, against a cap's window of 20 mm."""
_PLAN_SUSPENDED = 1  # the plan table's head: [0, 1] 1.0 while the guard drives


@njit(i8(A, R, RM, i8, f8, b1, R, f8[::1], A, M, f8, f8, RM, M, f8, A), cache=True)
def control_period(
    st, c, samples, n, end_m, finished, env,
    W, relay, plan, q7_meas, q7_ref,
    EC, ES, t_s, per,
):  # fmt: skip  # pragma: no cover (compiled)
    """The PD's period into ``per[P_S:P_S + 10]``, the cycle on it at ``q7_meas`` (its
    slots in ``res``), q7's next reference from ``plan`` (a table of
    :meth:`control.q7_plan.Q7Plan.table`; none: the relay's) unless its guard drives,
    the events of its references; the period's cells in ``per``."""
    flags = sc.pd_step(st, c, samples, n, end_m, finished, env, per[P_S : P_S + sc.N_SAMPLE])
    per[P_T] = t_s
    ref = np.empty((3, 3))
    for i in range(9):
        ref[i // 3, i % 3] = per[P_R + i]
    planning = plan[0, 0] > 0.5 and plan[0, _PLAN_SUSPENDED] < 0.5
    before = relay.copy() if planning else relay  # (the plan's velocity replaces its own)
    core.cycle_step(W, ref, relay, q7_meas, q7_ref)
    res = W[core.CW_RES : core.N_CW]
    per[P_Q7] = q7_meas
    per[P_DRY] = 1.0 if flags & sc.DRY else 0.0
    if int(res[core.C_FLAGS]) & ik_core.NO_POSE:  # as CycleOutput has it for no pose
        for j in range(6):
            per[P_Q + j] = math.nan
        for j in range(4):
            per[P_J + j] = 0.0
        per[P_Q7_REF], per[P_V7] = q7_ref, 0.0
        per[P_M], per[P_MP], per[P_SW] = math.inf, math.inf, 0.0
        return flags | STOP
    for j in range(6):
        per[P_Q + j] = res[core.C_Q + j]
    for j in range(4):
        per[P_J + j] = res[core.C_J + j]
    per[P_Q7_REF], per[P_V7] = res[core.C_Q7], res[core.C_V]
    per[P_M], per[P_MP] = res[core.C_M], res[core.C_MP]
    per[P_SW] = 1.0 if res[core.C_SW] > 0.5 else 0.0
    guard = 0
    if planning:
        over = max(0.0, plan_margin(plan, per[P_S])) + plan[0, 2]
        if res[core.C_M] > over:  # a margin crossed beyond the plan's: the relay takes over
            plan[0, _PLAN_SUSPENDED] = 1.0
            guard = GUARD
        else:  # the plan's q7 where the tool is now, its speed the step's
            dt = W[core.CW_CFG + 4]
            nxt = plan_step(plan, per[P_S], q7_ref, dt)
            # the relay's own decision undone but its switch: it starts from the plan's
            # velocity, direction and reversals when its guard takes over; and the plan
            # keeps the motor's rule as the relay does (a reversal too soon: it waits)
            on = relay[core.RS_ON]
            relay[:] = before
            relay[core.RS_ON] = on
            v = core.relay_admit(relay, (nxt - q7_ref) / dt)
            if v == 0.0:
                nxt = q7_ref
                plan[0, 3] = 0.0  # (the plan's step goes on from rest)
            per[P_Q7_REF], per[P_V7] = nxt, v
            core.relay_follow(relay, v)
    began = core.events_step(EC, ES, per[P_Q : P_Q + 7], per[P_J : P_J + 4])
    return flags | guard | (began << EVENTS_SHIFT)


class ControlPeriod:
    """A run's PD, cycle and event detector, a period at a time in one compiled call
    (:func:`control_period`); each keeps its own state, as when run through its own
    Python face.

    Args:
        pd: The program device (its path may grow between periods).
        cycle: The control cycle.
        detector: The event detector.
    """

    def __init__(self, pd: ProgramDevice, cycle: ControlCycle, detector: EventDetector) -> None:
        self.pd, self.cycle, self.detector = pd, cycle, detector
        self.per = np.zeros(N_HEAD)
        """The last period's cells (:data:`P_*`)."""
        # control_period's arguments but the period's own (q7, t): the path's part
        # (ProgramDevice.prepare) taken anew when the path changed (its revision)
        self._head: tuple = ()
        self._pd = (*pd.kernel_data(),)
        self._cycle = (*cycle.kernel_data(),)
        self._tail = (*detector.kernel_data(),)
        self._revision = -1
        self._plan = PLAN_EMPTY.copy()
        self.planned: Q7Plan | None = None
        """The plan q7 follows (None: the relay's case)."""
        self.waited = 0
        """Periods in a row the upkeep has waited (see :meth:`step`)."""

    def plan(
        self,
        plan: Q7Plan | None,
        axis: AxisLimits | None = None,
        guard_margin: float = 0.02,
        v_now_m_s: float = 0.0,
    ) -> None:
        """q7 from now on from ``plan`` within ``axis``'s speed and acceleration, from
        its velocity now (the relay its guard: see :data:`GUARD`), or the relay's
        (None)."""
        if plan is not None and axis is None:
            raise ValueError("a plan needs the axis's limits its steps keep")
        self.planned = plan
        if plan is None:
            self._plan = PLAN_EMPTY.copy()
        else:
            self._plan = plan.table(axis, guard_margin, v_now_m_s)

    @property
    def guarded(self) -> bool:
        """Whether the plan's guard drives q7 (since a margin crossed under the plan,
        until the next plan)."""
        return bool(self._plan[0, _PLAN_SUSPENDED] > 0.5)

    def upkeep_due(self, q7_measured_m: float) -> str | None:
        """What :meth:`step` at this q7 would work out before its period's computing:
        ``"path"``, the path grew (its new samples' speed envelope, and the arm's cap
        ahead); ``"arm"``, the arm's cap ahead alone (q7 or the tool has moved on); None,
        nothing (the period costs its computing alone)."""
        if self.pd.path.revision != self._revision or not self._head:
            return "path"
        return "arm" if self.pd.follow_due(q7_measured_m) else None

    def step(self, t_s: float, q7_measured_m: float, q7_ref_m: float, upkeep: bool = True) -> int:
        """One period at time ``t_s`` with q7 measured and its present reference; returns
        the result bits (``sc.DRY``, ``sc.DONE``, :data:`STOP`, :data:`GUARD`, the
        events'), the cells in :attr:`per`.

        ``upkeep`` False (a real-time loop short of time this period): what
        :meth:`upkeep_due` names waits, and the period runs on the path and the arm's
        cap as they were, for at most :data:`UPKEEP_WAIT_MAX` periods in a row (the
        path's old end is a stop, and the cap's window reaches far past the stopping
        distance: a few periods late, both are still safe)."""
        due = self.upkeep_due(q7_measured_m)
        if due is not None and not upkeep and self._head and self.waited < UPKEEP_WAIT_MAX:
            self.waited += 1
        else:
            self.waited = 0
            self.pd.follow(q7_measured_m)  # (the arm's cap ahead, at the q7 now)
            if due == "path":
                samples, end_m, finished, env = self.pd.prepare(q7_measured_m)
                self._head = (*self._pd, samples, len(samples), end_m, finished, env)
                self._head += self._cycle
                self._revision = self.pd.path.revision
        q7_arm = self.cycle.q7_for_arm(q7_measured_m)
        bits = control_period(*self._head, self._plan, q7_arm, q7_ref_m, *self._tail, t_s, self.per)
        self.per[P_Q7] = q7_measured_m  # (the row's q7 is the measured one)
        return bits

    def stopped(self, q7_ref_m: float) -> CycleOutput:
        """After a :data:`STOP`: the cycle's output for no pose (or its error raised, for
        a singular first pose; see :meth:`ControlCycle.step`)."""
        return self.cycle.output(self.cycle.last_slots(), q7_ref_m)

    def events(self, bits: int, t_s: float, cells: list[float]) -> list[Event]:
        """The events ``bits`` say began, ``cells`` the period's (``per.tolist()``)."""
        began = (bits & ~GUARD) >> EVENTS_SHIFT
        if not began:
            return []
        return self.detector.events(began, t_s, cells[P_Q : P_Q + 7], cells[P_J : P_J + 4])
