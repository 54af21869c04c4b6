"""The control period's numeric core, compiled (numba): the indicators J1..J4 (SPEC
section 4), the switch and relay and the q7 reference (section 5), the control cycle's
period on the analytic IK (:mod:`control.ik_core`, section 3) as one call, and the event
detector's step.

The formulas are documented where their Python faces are (:mod:`control.indicators`,
:mod:`control.relay`, :mod:`control.cycle`, :mod:`control.events`); this module holds
their one implementation.

Data layouts (float arrays):

- limits ``LIM`` (3, 7): rows centre, 1 / half range, and (row 2) 1 / (q3 limit +
  theta) on the lower [0] and upper [1] side;
- a control cycle's workspace ``W`` (:data:`N_CW`,): its constants, last solve and
  slots back to back (:func:`cycle_views`), one argument for seven.

Each kernel has its one signature (float64 arrays of any layout; an int passed for a
float is converted, never compiled for anew; an array of another type is refused):
compiled when this module is first imported, cached beside this file
(``cache=True``); nothing compiles in a period.
"""

from __future__ import annotations

import math

import numpy as np
from numba import boolean as b1
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types, void

from control.ik_core import (
    G_D23,
    G_L2,
    G_L3,
    G_L3E,
    G_THETA,
    N_GEOM,
    N_SOLVE,
    NO_POSE,
    O_ERR,
    O_RHO,
    UNREACHABLE,
    solve,
)

# the kernels' arrays, float64 of any layout: written (A, M) and read only (R, RM; an
# array of either kind passes)
A, M = f8[:], f8[:, :]
R, RM = types.Array(f8, 1, "A", readonly=True), types.Array(f8, 2, "A", readonly=True)
_PI = math.pi


@njit(void(R, RM, R, f8, b1, f8, A), cache=True)
def indicators(G, LIM, q, q7, has_q7, rho, J) -> None:
    """J1..J4 into ``J`` (4,) at q1..q6, q7 (in J1 when ``has_q7``) and the wrist
    centre's distance from z' ``rho`` [m] (negative: computed from q)."""
    j1 = 0.0
    for i in range(6):
        v = abs(q[i] - LIM[0, i]) * LIM[1, i]
        if v > j1:
            j1 = v
    if has_q7:
        v = abs(q7 - LIM[0, 6]) * LIM[1, 6]
        if v > j1:
            j1 = v
    if rho < 0.0:
        q23 = q[1] + q[2]
        rho = abs(G[G_L2] * math.cos(q[1]) - G[G_D23] * math.sin(q23) + G[G_L3] * math.cos(q23))
    bend = q[2] + G[G_THETA]
    J[0] = j1
    J[1] = 1.0 - rho / (G[G_L2] + G[G_L3E])  # (17)
    J[2] = 1.0 - abs(q[4]) / _PI  # (18)
    J[3] = 1.0 - bend * (LIM[2, 0] if bend <= 0.0 else LIM[2, 1])  # (23)


@njit(void(R, RM, RM, R, b1, M), cache=True, nogil=True)
def indicators_many(G, LIM, q, q7, has_q7, J) -> None:
    """:func:`indicators` of N poses: q (N, 6), q7 (N,), into J (N, 4)."""
    for i in range(q.shape[0]):
        indicators(G, LIM, q[i], q7[i], has_q7, -1.0, J[i])


# The relay's state ``st`` (:data:`N_RELAY`,): the switch (1.0 while connected), the
# velocity reference it gave last [m/s], the direction it last moved (-1, 0, +1: the
# last velocity of at least RS_THRESHOLD either way), the time since that direction began
# [s], its reversals, the periods a reversal was held back; then its settings: the
# hysteresis on the direction (on m+ - m), the least time between reversals [s], the
# velocity's acceleration limit [m/s^2] (0: none), the slope |m+ - m| at which the speed
# is v7 (0: v7 whatever the slope, the paper's), the period [s], the threshold speed of a
# direction [m/s]
RS_ON, RS_V, RS_DIR, RS_SINCE, RS_REVERSALS, RS_HELD = 0, 1, 2, 3, 4, 5
RS_HYST, RS_DWELL, RS_ACCEL, RS_SLOPE, RS_DT, RS_THRESHOLD = 6, 7, 8, 9, 10, 11
N_RELAY = 12


@njit(void(A, f8), cache=True)
def relay_follow(st, v) -> None:
    """The velocity reference ``v`` [m/s] given this period (the relay's own or, under
    a plan, the plan's) into the relay's state: its direction, the time since it began
    and the reversals (a velocity of at least the threshold the other way)."""
    st[RS_V] = v
    st[RS_SINCE] += st[RS_DT]
    if abs(v) >= st[RS_THRESHOLD]:
        d = 1.0 if v > 0.0 else -1.0
        if d != st[RS_DIR]:
            if st[RS_DIR] != 0.0:
                st[RS_REVERSALS] += 1.0
            st[RS_DIR] = d
            st[RS_SINCE] = 0.0


@njit(f8(A, f8), cache=True)
def relay_admit(st, v) -> float:
    """``v`` [m/s], or 0 where it would reverse q7 (at least the threshold the other way
    from the direction it last moved) sooner than the dwell after the last reversal:
    the motor's rule, for the relay's velocity and for a plan's alike."""
    if st[RS_DIR] != 0.0 and v * st[RS_DIR] < 0.0 and st[RS_SINCE] < st[RS_DWELL]:
        st[RS_HELD] += 1.0
        return 0.0
    return v


@njit(f8(A, f8, f8, f8, f8), cache=True)
def relay_decide(st, v7, deadband, margin, margin_plus) -> float:
    """The switch (``st[RS_ON]``, with its hysteresis ``deadband``) and the relay's q7
    velocity [m/s]: towards the side where m is lower (m+ at q7 + dq7), at v7 or (with a
    slope setting) at v7 scaled by |m+ - m| over it; the direction kept unless m+ - m
    says the other way by more than the hysteresis; no reversal sooner than the dwell
    after the last (the velocity held at 0 meanwhile); the velocity's change within the
    acceleration limit. 0 while off (reached within the limit)."""
    if st[RS_ON] > 0.5:
        st[RS_ON] = 1.0 if margin > -deadband else 0.0
    else:
        st[RS_ON] = 1.0 if margin > 0.0 else 0.0
    target = 0.0
    if st[RS_ON] > 0.5:
        slope = margin_plus - margin  # > 0: moving q7 up makes m worse
        d = 1.0 if slope < 0.0 else -1.0
        if st[RS_DIR] != 0.0 and d != st[RS_DIR] and abs(slope) <= st[RS_HYST]:
            d = st[RS_DIR]
        speed = v7
        if st[RS_SLOPE] > 0.0 and abs(slope) < st[RS_SLOPE]:
            speed = v7 * abs(slope) / st[RS_SLOPE]
        target = d * speed
    target = relay_admit(st, target)  # (too soon to reverse: stop and wait)
    v = target
    if st[RS_ACCEL] > 0.0:
        dv = st[RS_ACCEL] * st[RS_DT]
        v = min(max(target, st[RS_V] - dv), st[RS_V] + dv)
    relay_follow(st, v)
    return v


# cycle_step's output slots
C_Q, C_J, C_JP, C_M, C_MP, C_SW, C_V, C_Q7, C_RB, C_FLAGS, C_FLAGS_P, C_ERR = (
    0, 6, 10, 14, 15, 16, 17, 18, 19, 22, 23, 24,
)  # fmt: skip
N_CYCLE = 25

# A cycle's workspace W, back to back: G (N_GEOM,), LIM (3, 7), T (7,), frame (5, 3),
# cfg (7,), prev (7,), res (N_CYCLE,) (see cycle_step); one array, so that a period's
# call passes one argument for them, not seven (numba's dispatch: ~60 ns an argument)
CW_LIM = N_GEOM
CW_T = CW_LIM + 21
CW_FRAME = CW_T + 7
CW_CFG = CW_FRAME + 15
CW_PREV = CW_CFG + 7
CW_RES = CW_PREV + 7
N_CW = CW_RES + N_CYCLE


def cycle_views(W: np.ndarray) -> tuple[np.ndarray, ...]:
    """G, LIM, T, frame, cfg, prev, res as views of a cycle's workspace (:data:`N_CW`,)."""
    return (
        W[:CW_LIM],
        W[CW_LIM:CW_T].reshape(3, 7),
        W[CW_T:CW_FRAME],
        W[CW_FRAME:CW_CFG].reshape(5, 3),
        W[CW_CFG:CW_PREV],
        W[CW_PREV:CW_RES],
        W[CW_RES:N_CW],
    )


@njit(void(f8[::1], RM, A, f8, f8), cache=True)
def cycle_step(W, ref, relay, q7_meas, q7_ref) -> None:
    """One control period (SPEC section 5) into ``res`` (:data:`N_CYCLE`,), the
    workspace ``W`` holding (:func:`cycle_views`):

    ``frame`` (5, 3): R_base_path's rows, p_base_path, s c (the signed axis direction);
    ``cfg`` (7,): k1, k2, k3, dq7, dt, hold (1.0: q7 held), and the relay's v7; ``T``
    (7,): the thresholds J1..J4, the deadband, the q7 range; ``prev`` (7,): the last
    q1..q6 and (slot 6) whether there is one. ``ref`` (3, 3): the PD's r, a, b in the
    path frame; ``relay`` (1,): the switch's state. An unreachable pose at the measured q7
    (the boundary) or a singular one without a last solve flags ``res[C_FLAGS]`` and
    leaves the rest of the period undone."""
    G, LIM, T = W[:CW_LIM], W[CW_LIM:CW_T].reshape((3, 7)), W[CW_T:CW_FRAME]
    frame, cfg = W[CW_FRAME:CW_CFG].reshape((5, 3)), W[CW_CFG:CW_PREV]
    prev, res = W[CW_PREV:CW_RES], W[CW_RES:N_CW]
    rb = np.empty(3)
    a = np.empty(3)
    b = np.empty(3)
    for i in range(3):
        rb[i] = frame[i, 0] * ref[0, 0] + frame[i, 1] * ref[0, 1] + frame[i, 2] * ref[0, 2]
        rb[i] += frame[3, i] + q7_meas * frame[4, i]
        a[i] = frame[i, 0] * ref[1, 0] + frame[i, 1] * ref[1, 1] + frame[i, 2] * ref[1, 2]
        b[i] = frame[i, 0] * ref[2, 0] + frame[i, 1] * ref[2, 1] + frame[i, 2] * ref[2, 2]
        res[C_RB + i] = rb[i]
    k1, k2, k3 = int(cfg[0]), int(cfg[1]), int(cfg[2])
    out = np.empty(N_SOLVE)
    has_prev = prev[6] > 0.5
    f = solve(G, rb, a, b, k1, k2, k3, prev[0], prev[3], has_prev, out)
    res[C_FLAGS] = f
    res[C_FLAGS_P] = 0.0
    res[C_ERR] = out[O_ERR]
    if f & NO_POSE:
        return
    for j in range(6):
        res[C_Q + j] = out[j]
        prev[j] = out[j]
    prev[6] = 1.0
    J = res[C_J : C_J + 4]
    indicators(G, LIM, out, q7_meas, True, out[O_RHO], J)
    margin = max(max(J[0] - T[0], J[1] - T[1]), max(J[2] - T[2], J[3] - T[3]))
    res[C_M] = margin
    res[C_MP] = math.inf
    res[C_SW], res[C_V], res[C_Q7] = 0.0, 0.0, q7_ref
    if cfg[5] > 0.5:
        return
    q7p = q7_meas + cfg[3]
    rp = np.empty(3)
    for i in range(3):
        rp[i] = rb[i] + cfg[3] * frame[4, i]
    out_p = np.empty(N_SOLVE)
    fp = solve(G, rp, a, b, k1, k2, k3, out[0], out[3], True, out_p)
    res[C_FLAGS_P] = fp
    margin_plus = math.inf
    if not fp & UNREACHABLE:
        Jp = res[C_JP : C_JP + 4]
        indicators(G, LIM, out_p, q7p, True, out_p[O_RHO], Jp)
        margin_plus = max(max(Jp[0] - T[0], Jp[1] - T[1]), max(Jp[2] - T[2], Jp[3] - T[3]))
    res[C_MP] = margin_plus
    v = relay_decide(relay, cfg[6], T[4], margin, margin_plus)
    res[C_SW], res[C_V] = relay[0], v
    res[C_Q7] = min(max(q7_ref + v * cfg[4], T[5]), T[6])


@njit(void(f8[::1], types.UniTuple(f8, 9), A, f8, f8), cache=True)
def cycle_step_at(W, ref, relay, q7_meas, q7_ref) -> None:
    """:func:`cycle_step` of a reference given as nine numbers (r, a, b: a PathSample's
    three tuples added, cheaper to pass than to copy into an array from Python)."""
    R3 = np.empty((3, 3))
    for i in range(9):
        R3[i // 3, i % 3] = ref[i]
    cycle_step(W, R3, relay, q7_meas, q7_ref)


# --- events (control.events) ------------------------------------------------------------

# EC (constants, rows of 7): the band edges that count as "at the limit" (lower, upper),
# 1.0 where a step of more than pi is a wrap at +-pi, the largest step that is not a jump
# (inf for q7), 1 / (the joint's top speed x the period) (0 for q7); [EC_J, 0..1]: the
# shoulder's J2 and the wrist's J3 thresholds
EC_LO, EC_HI, EC_WRAPS, EC_ALLOWED, EC_INV_STEP, EC_J = range(6)
# ES (state, rows of 7): the last references, whether at the limit, whether jumping, the
# period's steps; [ES_FLAGS]: 0 there is a last reference, 1 in the shoulder, 2 in the
# wrist, 3 the largest step over its speed so far
ES_LAST, ES_AT, ES_JUMP, ES_STEP, ES_FLAGS = range(5)
# what began, the bits of events_step's result
EV_LIMIT, EV_WRAP, EV_JUMP = 1, 1 << 7, 1 << 14  # each shifted by the joint (0..6)
EV_SHOULDER, EV_WRIST = 1 << 21, 1 << 22


@njit(i8(RM, M, R, R), cache=True)
def events_step(EC, ES, values, J):
    """One period of the event detector on references ``values`` (q1..q6, q7) and
    ``J``: the events that began, as bits (``EV_*``), the steps in ``ES[ES_STEP]``."""
    began = 0
    has_last = ES[ES_FLAGS, 0] > 0.5
    worst = ES[ES_FLAGS, 3]
    for i in range(7):
        v = values[i]
        at = v <= EC[EC_LO, i] or v >= EC[EC_HI, i]
        step = v - ES[ES_LAST, i] if has_last else 0.0
        ES[ES_STEP, i] = step
        wrapped = EC[EC_WRAPS, i] > 0.5 and abs(step) > _PI
        if wrapped:
            began |= EV_WRAP << i
        elif at and ES[ES_AT, i] < 0.5:
            began |= EV_LIMIT << i
        ES[ES_AT, i] = 1.0 if at else 0.0
        if i < 6 and has_last:
            # a wrap from +pi to -pi is a jump too: the joint cannot pass its limit
            jumping = abs(step) > EC[EC_ALLOWED, i]
            if jumping and ES[ES_JUMP, i] < 0.5:
                began |= EV_JUMP << i
            ES[ES_JUMP, i] = 1.0 if jumping else 0.0
            worst = max(worst, abs(step) * EC[EC_INV_STEP, i])
        ES[ES_LAST, i] = v
    shoulder = J[1] >= EC[EC_J, 0]
    if shoulder and ES[ES_FLAGS, 1] < 0.5:
        began |= EV_SHOULDER
    wrist = J[2] >= EC[EC_J, 1]
    if wrist and ES[ES_FLAGS, 2] < 0.5:
        began |= EV_WRIST
    ES[ES_FLAGS, 0] = 1.0
    ES[ES_FLAGS, 1] = 1.0 if shoulder else 0.0
    ES[ES_FLAGS, 2] = 1.0 if wrist else 0.0
    ES[ES_FLAGS, 3] = worst
    return began
