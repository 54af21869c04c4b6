"""The analytic IK, compiled (numba): SPEC section 3 for one configuration, one pose or
many, the one implementation that :func:`control.kinematics.ik`, ``ik_all``,
:func:`control.ik_batch.ik_batch` and the control cycle (:mod:`control.core`) run. It
never raises: a solve reports what went wrong in its flags (:data:`UNREACHABLE`,
:data:`SHOULDER`, :data:`WRIST`, :data:`DEGENERATE`, :data:`BAD_FRAME`) and its Python
face raises the project's error.

Data layouts (float arrays):

- geometry ``G`` (:data:`N_GEOM`,): ``G_*`` indices, from :func:`geometry_array`;
- one solve's ``out`` (:data:`N_SOLVE`,): q1..q6, the actual k1 turn, rho (the wrist
  centre's distance from z' [m]), and the value an error is about (the distance out of
  reach [m], rho, or the signed sin q5).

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
