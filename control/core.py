"""The control period's numeric core, compiled (numba): the analytic IK (SPEC section
3), the indicators J1..J4 (section 4), the switch and relay and the q7 reference
(section 5), as one call per period.

The formulas are documented where their Python faces are (:mod:`control.kinematics`,
:mod:`control.indicators`, :mod:`control.relay`, :mod:`control.cycle`); this module
holds their one implementation: :func:`control.kinematics.ik`, ``ik_all``,
:func:`control.ik_batch.ik_batch`, the indicators and :class:`control.cycle.ControlCycle`
all run it. It never raises: a solve reports what went wrong in its flags
(:data:`UNREACHABLE`, :data:`SHOULDER`, :data:`WRIST`, :data:`DEGENERATE`) and its
Python face raises the project's error.

Data layouts (float arrays):

- geometry ``G`` (:data:`N_GEOM`,): ``G_*`` indices, from :func:`geometry_array`;
- limits ``LIM`` (3, 7): rows centre, 1 / half range, and (row 2) 1 / (q3 limit +
  theta) on the lower [0] and upper [1] side;
- one solve's ``out`` (:data:`N_SOLVE`,): q1..q6, the actual k1 turn, rho (the wrist
  centre's distance from z' [m]), and the value an error is about (the distance out of
  reach [m], rho, or the signed sin q5);
- a control cycle's workspace ``W`` (:data:`N_CW`,): its constants, last solve and
  slots back to back (:func:`cycle_views`), one argument for seven.

The solves' atan2 is :func:`atan2_select` (branch-free, within 2 ulp of math's), so
that a batch takes its poses' atan2 in one vectorised pass and gives the numbers a
single solve gives.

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

# the kernels' arrays, float64 of any layout: written (A, M) and read only (R, RM; an
# array of either kind passes); int64 (IA)
A, M, IA = f8[:], f8[:, :], i8[:]
R, RM = types.Array(f8, 1, "A", readonly=True), types.Array(f8, 2, "A", readonly=True)

SHOULDER_EPS_M = 1e-9  # the wrist centre this near the z' axis: q1 undefined [m]
WRIST_EPS = 1e-9  # |sin q5| below this: q4 undefined
UNIT_TOL = 1e-6  # on |a| = |b| = 1 and a . b = 0 of a tool frame
_UNIT_TOL2 = 2.0 * UNIT_TOL  # on |a|^2 - 1, the same to first order
_REACH_TOL = 1e-12  # |c3| up to 1 + this is clipped to 1 (rounding at full stretch)
_PI = math.pi
_TWO_PI = 2.0 * math.pi

# a solve's flags
UNREACHABLE, SHOULDER, WRIST, DEGENERATE, BAD_FRAME = 1, 2, 4, 8, 16
NO_POSE = UNREACHABLE | SHOULDER | WRIST  # the flags of a solve that gives no pose

G_L1, G_L2, G_L3E, G_L4, G_COS_T, G_SIN_T, G_THETA, G_SUMSQ, G_INV2, G_L3, G_D23 = range(11)
N_GEOM = 11
N_SOLVE = 9
O_K1, O_RHO, O_ERR = 6, 7, 8


def geometry_array(L1, L2, L3, L4, d23) -> np.ndarray:
    """``G`` of an arm (lengths [m])."""
    L3e, theta = math.hypot(d23, L3), math.atan2(d23, L3)
    return np.array(
        [L1, L2, L3e, L4, math.cos(theta), math.sin(theta), theta]
        + [L2 * L2 + L3e * L3e, 0.5 / (L2 * L3e), L3, d23]
    )


# atan2 for the solves, in a form the compiler vectorises for a batch (selects, no
# branches, no libm call): the reduction to [0, 1] by |y|, |x|, then Cephes' atan (its
# rational P/Q on |u| <= 0.66, u = (t - 1) / (t + 1) above): within 2 ulp of math.atan2,
# signed zeros and the axes as it has them
_AT_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_AT_Q = (
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - its double


@njit(f8(f8, f8), cache=True, inline="always", error_model="numpy")
def atan2_select(y, x) -> float:
    """atan2(y, x) of finite y, x without a branch (see above)."""
    ax, ay = abs(x), abs(y)
    steep = ay > ax
    num = ax if steep else ay
    den = ay if steep else ax
    t = num / den if den > 0.0 else 0.0
    big = t > 0.66
    u = (t - 1.0) / (t + 1.0) if big else t
    z = u * u
    p0, p1, p2, p3, p4 = _AT_P
    q0, q1, q2, q3, q4 = _AT_Q
    p = (((p0 * z + p1) * z + p2) * z + p3) * z + p4
    q = ((((z + q0) * z + q1) * z + q2) * z + q3) * z + q4
    r = u + u * (z * p / q)
    r = (0.25 * _PI + 0.5 * _MOREBITS + r) if big else r
    r = (0.5 * _PI - r + _MOREBITS) if steep else r
    r = (_PI - r) if math.copysign(1.0, x) < 0.0 else r
    return math.copysign(r, y)


@njit(void(f8[::1], f8[::1], f8[::1]), cache=True, error_model="numpy")
def atan2_many(y, x, out) -> None:
    """out = atan2(y, x), element by element (:func:`atan2_select`, vectorised)."""
    for i in range(y.shape[0]):
        out[i] = atan2_select(y[i], x[i])


_V6 = types.UniTuple(f8, 6)


@njit(
    types.Tuple((i8, _V6, _V6, f8, f8, f8))(R, R, R, R, i8, i8, i8, f8, f8, b1),
    cache=True,
    inline="always",
)
def solve_pairs(G, r, a, b, k1, k2, k3, q1_prev, q4_prev, has_prev):
    """:func:`solve` up to its six atan2: the flags, the atan2's arguments Y, X of
    q1..q6 (each q from its atan2 as :func:`solve_finish` has it), rho (the wrist
    centre's distance from z' [m]), the value an error is about, and |sin q5|. A batch
    takes its atan2 in one vectorised pass (:func:`atan2_many`), a single solve one by
    one: the same function (:func:`atan2_select`), the same numbers.

    The arm plane is worked in with the signed radial coordinate ``rs`` of the wrist
    centre (rho in front, -rho for the shoulder-back solutions), which folds (8) into
    (7); q2 comes from one atan2 of the difference of the angles (7) and (9), and the
    sine and cosine of q2 + q3 from the forearm's direction. (13)-(15) in their atan2
    forms: the same value and branch as the arccos forms (sign(k3 k4 k5) = sign(s4),
    since k4 = s5 s4 c23 and sign(k5) = sign(c23); |k6| = |s6|), full precision near
    q5 = 0 and q6 = 0, pi."""
    flags = 0
    ax, ay, az = a[0], a[1], a[2]
    bx, by, bz = b[0], b[1], b[2]
    L1, L2, L3e, L4 = G[G_L1], G[G_L2], G[G_L3E], G[G_L4]
    Rx = r[0] - L4 * ax
    Ry = r[1] - L4 * ay
    rho = math.sqrt(Rx * Rx + Ry * Ry)
    err = 0.0  # the value an error is about
    if rho < SHOULDER_EPS_M:
        if not has_prev:
            flags |= SHOULDER
            err = rho
        q1 = q1_prev if has_prev else 0.0
        s1, c1 = math.sin(q1), math.cos(q1)
        rs = Ry * c1 - Rx * s1
        y1, x1 = 0.0, 1.0
    else:
        y1, x1 = Rx, Ry  # (2): q1 = -atan2(Rx, Ry), in [-pi, pi]
        s1 = -Rx / rho
        c1 = Ry / rho
        rs = rho
        if k1 != 0:
            s1 = -s1
            c1 = -c1
            rs = -rho
    h = r[2] - L4 * az - L1
    d2 = rs * rs + h * h
    c3 = (d2 - G[G_SUMSQ]) * G[G_INV2]  # (4)
    if not -1.0 <= c3 <= 1.0:
        if not -1.0 - _REACH_TOL <= c3 <= 1.0 + _REACH_TOL:
            if not flags & SHOULDER:
                err = math.sqrt(d2)
            flags |= UNREACHABLE
        c3 = 1.0 if c3 > 0.0 else -1.0
    s3 = k2 * math.sqrt(1.0 - c3 * c3)  # (5)
    # (3), (21): q3 = atan2(s3, c3) - theta
    # (6)-(9): q2 = alpha - phi, (rs, h) = d (cos alpha, sin alpha) and
    # (L2 + L3e c3, L3e s3) = d (cos phi, sin phi)
    X = L2 + L3e * c3
    Y = L3e * s3
    d2c2 = rs * X + h * Y
    d2s2 = h * X - rs * Y
    if d2 > 0.0:
        # the forearm (offset included) runs from the elbow L2 (c2, s2) to (rs, h) at
        # the angle q2 + q3 + theta
        fr = rs - L2 * d2c2 / d2
        fz = h - L2 * d2s2 / d2
        cos_t, sin_t = G[G_COS_T], G[G_SIN_T]
        c23 = (fr * cos_t + fz * sin_t) / L3e
        s23 = (fz * cos_t - fr * sin_t) / L3e
    else:  # the wrist centre on the shoulder (only when L2 = L3e): q2 is free
        flags |= DEGENERATE
        q3 = atan2_select(s3, c3) - G[G_THETA]
        if q3 < -_PI:
            q3 += _TWO_PI
        q2 = atan2_select(d2s2, d2c2)
        s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
    # a in the arm-plane frame (f, n, e2): a = c5 f + s5 (-c4 e2 + s4 n)
    a_e2 = ax * c1 + ay * s1
    a_r = ay * c1 - ax * s1
    a_f = a_r * c23 + az * s23
    a_n = az * c23 - a_r * s23
    s5_abs = math.sqrt(a_e2 * a_e2 + a_n * a_n)
    # (13): q5 = k3 atan2(s5_abs, a_f)
    if s5_abs < WRIST_EPS:
        if not has_prev:
            if not flags & (SHOULDER | UNREACHABLE):
                err = k3 * s5_abs
            flags |= WRIST
        q4 = q4_prev if has_prev else 0.0
        s4, c4 = math.sin(q4), math.cos(q4)
        y4, x4 = 0.0, 1.0
    else:  # (14): q4 = atan2(s4, c4)
        s4 = k3 * a_n / s5_abs
        c4 = -k3 * a_e2 / s5_abs
        y4, x4 = s4, c4
    # (15): b = c6 e5 + s6 (a x e5), e5 = (0, c4, s4) in (f, n, e2)
    b_e2 = bx * c1 + by * s1
    b_r = by * c1 - bx * s1
    b_f = b_r * c23 + bz * s23
    b_n = bz * c23 - b_r * s23
    s6 = b_f * (a_n * s4 - a_e2 * c4) + a_f * (b_e2 * c4 - b_n * s4)
    # q6 = atan2(s6, b_n c4 + b_e2 s4)
    Y = (y1, d2s2, s3, y4, s5_abs, s6)
    X = (x1, d2c2, c3, x4, a_f, b_n * c4 + b_e2 * s4)
    return flags, Y, X, rho, err, s5_abs


@njit(types.Tuple((_V6, i8))(f8, _V6, i8, i8, f8, f8, f8, f8, b1), cache=True, inline="always")
def solve_finish(theta, A, k1, k3, rho, s5_abs, q1_prev, q4_prev, has_prev):
    """q1..q6 from the atan2 ``A`` of :func:`solve_pairs`'s pairs (at a singular pose
    q1 or q4 kept, or 0), and the actual k1 turn."""
    if rho < SHOULDER_EPS_M:
        q1 = q1_prev if has_prev else 0.0
        k1_turn = k1
    else:
        q1 = -A[0]
        k1_turn = 0
        if k1 != 0:
            k1_turn = 1 if q1 <= 0.0 else -1
            q1 += _PI * k1_turn
    q3 = A[2] - theta
    if q3 < -_PI:
        q3 += _TWO_PI
    q4 = (q4_prev if has_prev else 0.0) if s5_abs < WRIST_EPS else A[3]
    return (q1, A[1], q3, q4, k3 * A[4], A[5]), k1_turn


@njit(i8(R, R, R, R, i8, i8, i8, f8, f8, b1, A), cache=True)
def solve(G, r, a, b, k1, k2, k3, q1_prev, q4_prev, has_prev, out) -> int:
    """One configuration's IK of the tool frame (r, a, b) in the base frame into
    ``out`` (q1..q6, and the rest of :data:`N_SOLVE` when it has room for them: an
    ``out`` of six is q alone); the flags. With ``has_prev``, q1 (shoulder) and q4
    (wrist) are kept from ``q1_prev``, ``q4_prev`` at a singular pose; without, the pose
    is flagged and the solve goes on with 0 there (a batch's rows are zeroed by the
    caller). The formulas: :func:`solve_pairs`, :func:`solve_finish`, their atan2
    :func:`atan2_select` (a batch's are the same numbers)."""
    flags, Y, X, rho, err, s5_abs = solve_pairs(G, r, a, b, k1, k2, k3, q1_prev, q4_prev, has_prev)
    A6 = (
        atan2_select(Y[0], X[0]),
        atan2_select(Y[1], X[1]),
        atan2_select(Y[2], X[2]),
        atan2_select(Y[3], X[3]),
        atan2_select(Y[4], X[4]),
        atan2_select(Y[5], X[5]),
    )
    q, k1_turn = solve_finish(G[G_THETA], A6, k1, k3, rho, s5_abs, q1_prev, q4_prev, has_prev)
    out[0], out[1], out[2], out[3], out[4], out[5] = q
    if out.shape[0] >= N_SOLVE:
        out[O_K1], out[O_RHO], out[O_ERR] = k1_turn, rho, err
    return flags


@njit(i8(R, R, R), cache=True)
def frame_flags(r, a, b) -> int:
    """:data:`BAD_FRAME` unless r, a, b are three vectors, finite, and a, b orthonormal
    (within :data:`UNIT_TOL`); 0 otherwise."""
    if r.shape[0] != 3 or a.shape[0] != 3 or b.shape[0] != 3:
        return BAD_FRAME
    s = 0.0
    for i in range(3):
        s += r[i] + a[i] + b[i]
    if not math.isfinite(s):
        return BAD_FRAME
    na2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] - 1.0
    nb2 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2] - 1.0
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if not (-_UNIT_TOL2 < na2 < _UNIT_TOL2 and -_UNIT_TOL2 < nb2 < _UNIT_TOL2):
        return BAD_FRAME
    if not -UNIT_TOL < dot < UNIT_TOL:
        return BAD_FRAME
    return 0


HAS_PREV = 16  # in an ik_one code: q holds the previous q1, q4 on entry


def config_code(k1: int, k2: int, k3: int) -> int:
    """The code of configuration K in :func:`ik_one` (0..11; add :data:`HAS_PREV`)."""
    return (k1 + 1) + 3 * ((k2 + 1) // 2) + 6 * ((k3 + 1) // 2)


@njit(i8(R, R, R, R, i8, A), cache=True)
def ik_one(G, r, a, b, code, q) -> int:
    """:func:`solve` after :func:`frame_flags` (nothing solved on a bad frame) as
    :func:`control.kinematics.ik` calls it, in six arguments (numba's dispatch costs
    about 60 ns an argument): the configuration in ``code`` (:func:`config_code`),
    q1..q6 into ``q`` (6,); with ``code & HAS_PREV``, q[0] and q[3] hold the previous
    q1 and q4 on entry. The flags; ``q`` is left as it was on a bad frame."""
    bad = frame_flags(r, a, b)
    if bad:
        return bad
    c = code & 15
    k1, k2, k3 = c % 3 - 1, 2 * ((c // 3) % 2) - 1, 2 * (c // 6) - 1
    has_prev = code & HAS_PREV != 0
    return solve(G, r, a, b, k1, k2, k3, q[0], q[3], has_prev, q)


_BLOCK = 512  # poses a pass of solve_many (its scratch, 80 KB, stays in the cache)


@njit(void(R, RM, RM, RM, i8, i8, i8, M, IA), cache=True, nogil=True)
def solve_many(G, r, a, b, k1, k2, k3, q, flags) -> None:
    """:func:`solve` of N poses (rows of r, a, b) into ``q`` (N, 6) and ``flags`` (N,),
    :data:`_BLOCK` poses a pass: each frame checked (:func:`frame_flags`), the pairs
    (:func:`solve_pairs`), their atan2 in one vectorised pass (:func:`atan2_many`,
    within 2 ulp of math's), the angles (:func:`solve_finish`); a row with any flag is
    zeros. Without the GIL: threads may share a batch."""
    n = r.shape[0]
    Y, X, A6 = np.empty(6 * _BLOCK), np.empty(6 * _BLOCK), np.empty(6 * _BLOCK)
    rho, s5 = np.empty(_BLOCK), np.empty(_BLOCK)
    theta = G[G_THETA]
    for start in range(0, n, _BLOCK):
        m = min(_BLOCK, n - start)
        for k in range(m):
            i = start + k
            f = frame_flags(r[i], a[i], b[i])
            if f == 0:
                f, Yi, Xi, rho_i, _, s5_i = solve_pairs(
                    G, r[i], a[i], b[i], k1, k2, k3, 0.0, 0.0, False
                )
                rho[k], s5[k] = rho_i, s5_i
                for j in range(6):
                    Y[6 * k + j], X[6 * k + j] = Yi[j], Xi[j]
            else:
                rho[k] = s5[k] = 1.0
                for j in range(6):
                    Y[6 * k + j], X[6 * k + j] = 0.0, 1.0
            flags[i] = f
        atan2_many(Y[: 6 * m], X[: 6 * m], A6[: 6 * m])
        for k in range(m):
            i = start + k
            if flags[i]:
                for j in range(6):
                    q[i, j] = 0.0
                continue
            c = 6 * k
            A_k = (A6[c], A6[c + 1], A6[c + 2], A6[c + 3], A6[c + 4], A6[c + 5])
            qk, _ = solve_finish(theta, A_k, k1, k3, rho[k], s5[k], 0.0, 0.0, False)
            for j in range(6):
                q[i, j] = qk[j]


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


@njit(void(R, RM, RM, R, b1, M), cache=True)
def indicators_many(G, LIM, q, q7, has_q7, J) -> None:
    """:func:`indicators` of N poses: q (N, 6), q7 (N,), into J (N, 4)."""
    for i in range(q.shape[0]):
        indicators(G, LIM, q[i], q7[i], has_q7, -1.0, J[i])


@njit(f8(A, f8, f8, f8, f8), cache=True)
def relay_decide(on, v7, deadband, margin, margin_plus) -> float:
    """The switch (``on[0]``, 1.0 while connected, with its hysteresis) and the relay's
    q7 velocity [m/s]: +-v7 towards the side where m is lower, 0 while off."""
    if on[0] > 0.5:
        on[0] = 1.0 if margin > -deadband else 0.0
    else:
        on[0] = 1.0 if margin > 0.0 else 0.0
    if on[0] < 0.5:
        return 0.0
    return v7 if margin_plus < margin else -v7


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
