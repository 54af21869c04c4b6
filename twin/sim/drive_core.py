"""The drives' numeric core, compiled (numba): the controllers, the motors' electrical
step and the rotor-inertia solve of one physics period, over seven drives at once.

The formulas are those of :mod:`twin.sim.drives` (its docstring says what each is); this
module holds their one implementation. The data travel as four float arrays so that a
period is one call with no Python objects in it:

- ``P`` (:data:`N_ROWS`, 7): per-drive constants, rows named by the ``P_*`` indices;
- ``S`` (:data:`N_SCALARS`,): shared constants, indexed by the ``S_*`` names;
- ``X`` (5, 7): the state, rows ``X_CURRENT`` [A], ``X_VOLTAGE`` [V], ``X_INTEGRAL``
  [rad s; m s], ``X_OBSERVER`` (each observer's x), ``X_DISTURBANCE`` [N m; N];
- ``F`` (2,): ``F_STARTED`` (the observers have their first speed), ``F_SATURATED``
  (a voltage hit the supply in the last control step), 0.0 or 1.0.

The four live in one array, the drives' workspace ``W`` (:data:`N_WORK`,; P, S, X, F
are views of it, :func:`work_views`), and a twin's own numbers (the references ``REF``,
the joints' limits, the command ``cmd``) in another, ``T`` (:data:`N_TWIN`,;
:func:`twin_views`): a period's call passes two arrays, not eight (numba's dispatch
costs about 60 ns an argument).

The twin's period is :func:`physics_step`, one call per physics period between the
PyBullet calls: it takes the world's readings (PyBullet's state, and the links' mass
matrix and bias, :mod:`twin.sim.dynamics`, in one array, the world's joint order:
``LAYOUT_*``), the cycle's command
(``CMD_*``) and the references kept between periods (``REF_*``), and returns the links'
torques in the world's order.

Each kernel has its one signature (float64 arrays of any layout, float64 and int64
scalars: an int passed for a float is converted, never compiled for anew; an array of
another type is refused), so it is compiled when this module is first imported and
cached beside this file (``cache=True``): a later process loads it, and nothing
compiles in a period.
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types, void

# the kernels' arrays, float64 of any layout: written (A, M) and read only (R, RM; an
# array of either kind passes)
A, M = f8[:], f8[:, :]
R, RM = types.Array(f8, 1, "A", readonly=True), types.Array(f8, 2, "A", readonly=True)

# --- P rows: per-drive constants (told: what the controller is given; plant: as it is)
P_OMEGA = 0  # position-loop bandwidth [rad/s]
P_R = 1  # told resistance [ohm]
P_DECAY = 2  # told exp(-R dt / L)
P_EMF = 3  # n K_w [V s/rad; V s/m]
P_KT = 4  # n K_M [N m/A; N/A]
P_JN = 5  # nominal inertia (J_E + J_nom) n^2 [kg m^2; kg]
P_REFL = 6  # rotor's reflected inertia J_E n^2 [kg m^2; kg]
P_VISC = 7  # told viscous friction
P_COUL = 8  # told Coulomb friction
P_PLANT_R = 9  # the plant's resistance [ohm]
P_PLANT_DECAY = 10  # the plant's exp(-R dt / L)
P_PLANT_VISC = 11
P_PLANT_COUL = 12
N_ROWS = 13

# --- S: shared constants
S_ZETA = 0
S_KI = 1  # integral gain [1/s^3]
S_DT = 2  # physics period [s]
S_LIM = 3  # supply [V]
S_KY = 4  # amplifier gain, told
S_OBS_G = 5  # observer bandwidth [rad/s]
S_OBS_DECAY = 6  # exp(-g dt)
S_PLANT_KY = 7
S_Q7_PI = 8  # 1.0: q7 by the plain PI (KP7, KI7)
S_KP7 = 9
S_KI7 = 10
S_MODEL = 11  # 1.0: computed torque (needs the told M and h), else PID + observer
N_SCALARS = 12

X_CURRENT, X_VOLTAGE, X_INTEGRAL, X_OBSERVER, X_DISTURBANCE = 0, 1, 2, 3, 4
N_STATE = 5
F_STARTED, F_SATURATED = 0, 1
N_FLAGS = 2

# --- W: P, S, X, F back to back
W_S = N_ROWS * 7
W_X = W_S + N_SCALARS
W_F = W_X + N_STATE * 7
N_WORK = W_F + N_FLAGS

COULOMB_SMOOTH = 1e-3  # [rad/s] or [m/s]: width of the tanh that smooths Coulomb friction
_TWO_PI = 2.0 * math.pi


@njit(f8(f8), cache=True)
def wrap_pi(x: float) -> float:
    """x into [-pi, pi] (the nearest multiple of 2 pi taken off; math.remainder's)."""
    n = np.round(x / _TWO_PI)
    return x - n * _TWO_PI


@njit(A(RM, i8, i8, R), cache=True)
def friction(P, row_visc: int, row_coul: int, qd):
    """Friction opposing the speeds ``qd``: viscous plus smoothed Coulomb."""
    out = np.empty(7)
    for j in range(7):
        out[j] = P[row_visc, j] * qd[j] + P[row_coul, j] * math.tanh(qd[j] / COULOMB_SMOOTH)
    return out


@njit(void(RM, R, M, A, R, R, R, R, R, RM, R), cache=True)
def control_voltages(P, S, X, F, q_ref, qd_ref, qdd_ref, q, qd, M, h) -> None:
    """Set ``X[X_VOLTAGE]`` for the coming period (``F[F_SATURATED]`` too).

    ``M`` (7, 7), ``h`` (7,): the link mass matrix and bias as the controller is told,
    used by computed torque only (any arrays otherwise)."""
    zeta, ki, dt, lim = S[S_ZETA], S[S_KI], S[S_DT], S[S_LIM]
    acc = np.empty(7)
    for j in range(7):
        w = P[P_OMEGA, j]
        e = q_ref[j] - q[j]
        v = X[X_VOLTAGE, j]
        if -lim < v < lim:  # no integration while saturated (anti-windup)
            X[X_INTEGRAL, j] += e * dt
        acc[j] = qdd_ref[j] + 2.0 * zeta * w * (qd_ref[j] - qd[j]) + w * w * e
        acc[j] += ki * X[X_INTEGRAL, j]
    torque = np.empty(7)
    if S[S_MODEL] > 0.5:
        fric = friction(P, P_VISC, P_COUL, qd)
        for j in range(7):
            link = 0.0
            for k in range(7):
                link += M[j, k] * acc[k]
            torque[j] = link + P[P_REFL, j] * acc[j] + h[j] + fric[j]
    else:
        g, e = S[S_OBS_G], S[S_OBS_DECAY]
        if F[F_STARTED] < 0.5:  # a drive starts with d = 0 (it knows no load yet)
            for j in range(7):
                X[X_OBSERVER, j] = g * P[P_JN, j] * qd[j]
            F[F_STARTED] = 1.0
        for j in range(7):
            p = P[P_JN, j] * qd[j]
            x = X[X_OBSERVER, j] * e + (1.0 - e) * (P[P_KT, j] * X[X_CURRENT, j] + g * p)
            X[X_OBSERVER, j] = x
            X[X_DISTURBANCE, j] = x - g * p
            torque[j] = P[P_JN, j] * acc[j] + X[X_DISTURBANCE, j]
    ky = S[S_KY]
    saturated = 0.0
    for j in range(7):
        i_cmd = torque[j] / P[P_KT, j]
        # The voltage whose exact RL response over one period ends at i_cmd.
        d = P[P_DECAY, j]
        u = (P[P_R, j] * (i_cmd - d * X[X_CURRENT, j]) / (1.0 - d) + P[P_EMF, j] * qd[j]) / ky
        if u > lim:
            u, saturated = lim, 1.0
        elif u < -lim:
            u, saturated = -lim, 1.0
        X[X_VOLTAGE, j] = u
    if S[S_Q7_PI] > 0.5:
        # The paper's conveyor controller, U7 = kp e7 + kI integral(e7): its acceleration
        # is no longer the commanded one.
        u = S[S_KP7] * (q_ref[6] - q[6]) + S[S_KI7] * X[X_INTEGRAL, 6]
        if abs(u) >= lim:
            saturated = 1.0
        X[X_VOLTAGE, 6] = min(max(u, -lim), lim)
    F[F_SATURATED] = saturated


@njit(A(RM, R, M, R), cache=True)
def advance_currents(P, S, X, qd):
    """Integrate L di/dt = K_y U - R i - K_w n qd over one period (the plant's numbers)
    into ``X[X_CURRENT]``; the motor torques (forces) n K_M i at its end."""
    ky = S[S_PLANT_KY]
    out = np.empty(7)
    for j in range(7):
        d = P[P_PLANT_DECAY, j]
        i_inf = (ky * X[X_VOLTAGE, j] - P[P_EMF, j] * qd[j]) / P[P_PLANT_R, j]
        i = X[X_CURRENT, j] * d + (1.0 - d) * i_inf
        X[X_CURRENT, j] = i
        out[j] = P[P_KT, j] * i
    return out


@njit(A(RM, R), cache=True)
def _solve_spd(A, b):
    """x with A x = b, A symmetric positive definite (Cholesky, in place of a copy)."""
    n = b.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for k in range(i + 1):
            s = A[i, k]
            for m in range(k):
                s -= L[i, m] * L[k, m]
            if i == k:
                L[i, i] = math.sqrt(s)
            else:
                L[i, k] = s / L[k, k]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for m in range(i):
            s -= L[i, m] * y[m]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for m in range(i + 1, n):
            s -= L[m, i] * x[m]
        x[i] = s / L[i, i]
    return x


@njit(A(RM, R, M, R, RM, R), cache=True)
def link_torques(P, S, X, qd, M, h):
    """The torques (forces) to give PyBullet's links for the coming period: the currents
    advanced, less the plant's friction, less what the rotors' inertia takes of them
    (PyBullet knows the links, not the rotors: qdd from (M + J_r) qdd = tau_m - friction
    - h, and the links get tau_m - friction - J_r qdd)."""
    tau_m = advance_currents(P, S, X, qd)
    fric = friction(P, P_PLANT_VISC, P_PLANT_COUL, qd)
    drive = tau_m - fric
    A = M.copy()
    for j in range(7):
        A[j, j] += P[P_REFL, j]
    qdd = _solve_spd(A, drive - h)
    return drive - P[P_REFL] * qdd


@njit(A(RM, R, M, A, R, R, R, f8, R, R, R, R, RM, R, RM, R), cache=True)
def substep(P, S, X, F, q_ref, qd_ref, qdd_ref, ahead_s, lo, hi, q, qd, M, h, Mt, ht):
    """One physics period of the twin's drives: the references run on ``ahead_s`` past
    the control period's start at their speeds (revolute joints the short way round
    from where they are; a target past a limit held at it, its speed and acceleration
    zero), the controllers' voltages, and the links' torques (:func:`link_torques`).
    ``M``, ``h``: the plant's model at (q, qd); ``Mt``, ``ht``: the controller's."""
    target = np.empty(7)
    qd_sub = qd_ref.copy()
    qdd_sub = qdd_ref.copy()
    for j in range(6):
        target[j] = q[j] + wrap_pi(q_ref[j] + qd_ref[j] * ahead_s - q[j])
    target[6] = q_ref[6] + qd_ref[6] * ahead_s
    for j in range(7):
        if not lo[j] <= target[j] <= hi[j]:
            target[j] = min(max(target[j], lo[j]), hi[j])
            qd_sub[j] = 0.0
            qdd_sub[j] = 0.0
    control_voltages(P, S, X, F, target, qd_sub, qdd_sub, q, qd, Mt, ht)
    return link_torques(P, S, X, qd, M, h)


# --- a whole physics period from PyBullet's numbers as they come ----------------------

# The world's readings in one array (:func:`Cell.readings`), in its own joint order:
# LAYOUT_RAIL: the arm's seven joints, the rail first: q, qd, h (7 each), then M (7 x 7);
# LAYOUT_BELT: the arm's six, then the belt: q, qd, h (7 each), the arm's M (6 x 6),
# the belt's mass last (its own body: nothing couples it to the arm).
LAYOUT_BELT, LAYOUT_RAIL = 0, 1
READINGS_SIZE = (21 + 36 + 1, 21 + 49)

# The references between control periods, rows of REF (5, 7): the last period's
# references (q1..q7) and speeds (q7's: the filtered feed-forward), and the period's
# references, speeds and accelerations.
REF_LAST, REF_LAST_QD, REF_Q, REF_QD, REF_QDD = 0, 1, 2, 3, 4
# cmd: q1..q6 references [rad], q7's [m], q7's velocity [m/s], 1.0 for an emergency
# stop (the arm's references held where they last were), the control period [s], the
# low-pass gain of q7's velocity per period
CMD_Q7, CMD_V7, CMD_STOP, CMD_DT, CMD_GAIN = 6, 7, 8, 9, 10
N_CMD = 11

# --- T: REF (5, 7), the joints' lower and upper limits (7 each), cmd, back to back
T_LO = 5 * 7
T_HI = T_LO + 7
T_CMD = T_HI + 7
N_TWIN = T_CMD + N_CMD


def work_views(W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """P, S, X, F as views of the workspace ``W`` (:data:`N_WORK`,)."""
    return (
        W[:W_S].reshape(N_ROWS, 7),
        W[W_S:W_X],
        W[W_X:W_F].reshape(N_STATE, 7),
        W[W_F:N_WORK],
    )


def twin_views(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """REF, lo, hi, cmd as views of a twin's ``T`` (:data:`N_TWIN`,)."""
    return T[:T_LO].reshape(5, 7), T[T_LO:T_HI], T[T_HI:T_CMD], T[T_CMD:N_TWIN]


@njit(void(R, i8, A, A, A, M), cache=True)
def unpack(w, layout, q, qd, h, Mq):
    """Readings ``w`` in the world's ``layout`` into q, qd, h and M in q1..q7 order."""
    if layout == LAYOUT_RAIL:
        for j in range(7):
            a = (j + 1) % 7  # q_j is PyBullet's joint a (the rail is its joint 0)
            q[j], qd[j], h[j] = w[a], w[7 + a], w[14 + a]
            for k in range(7):
                Mq[j, k] = w[21 + 7 * a + (k + 1) % 7]
    else:
        for j in range(7):
            q[j], qd[j], h[j] = w[j], w[7 + j], w[14 + j]
        Mq[:, :] = 0.0
        for j in range(6):
            for k in range(6):
                Mq[j, k] = w[21 + 6 * j + k]
        Mq[6, 6] = w[57]


@njit(void(M, R), cache=True)
def period_references(REF, cmd):
    """The control period's references from the cycle's (``cmd``): speeds and
    accelerations by differences with the last period's (the revolute joints the short
    way round), q7's speed the relay's low-passed (its steps, often every period while
    it chatters, are not fed forward raw)."""
    dt = cmd[CMD_DT]
    if cmd[CMD_STOP] < 0.5:
        for j in range(6):
            REF[REF_Q, j] = cmd[j]
    else:
        for j in range(6):
            REF[REF_Q, j] = REF[REF_LAST, j]
    REF[REF_Q, 6] = cmd[CMD_Q7]
    v7 = REF[REF_LAST_QD, 6]
    v7 += (cmd[CMD_V7] - v7) * cmd[CMD_GAIN]
    for j in range(6):
        REF[REF_QD, j] = wrap_pi(REF[REF_Q, j] - REF[REF_LAST, j]) / dt
    REF[REF_QD, 6] = v7
    for j in range(6):
        REF[REF_QDD, j] = (REF[REF_QD, j] - REF[REF_LAST_QD, j]) / dt
    REF[REF_QDD, 6] = 0.0
    for j in range(7):
        REF[REF_LAST, j] = REF[REF_Q, j]
        REF[REF_LAST_QD, j] = REF[REF_QD, j]


@njit(types.UniTuple(f8, 7)(f8[::1], f8[::1], i8, f8, R, R, i8), cache=True)
def physics_step(W, T, sub, ahead_s, plant, told, layout):
    """Physics period ``sub`` of a control period (the first takes the cycle's command
    into the references), the drives' workspace ``W`` and the twin's ``T``:
    :func:`substep` on the plant's readings (``plant``; ``told``: the controller's, for
    computed torque: any array otherwise); the links' torques in the world's joint
    order."""
    P = W[:W_S].reshape((N_ROWS, 7))
    S = W[W_S:W_X]
    X = W[W_X:W_F].reshape((N_STATE, 7))
    F = W[W_F:N_WORK]
    REF = T[:T_LO].reshape((5, 7))
    lo, hi, cmd = T[T_LO:T_HI], T[T_HI:T_CMD], T[T_CMD:N_TWIN]
    if sub == 0:
        period_references(REF, cmd)
    q, qd, h = np.empty(7), np.empty(7), np.empty(7)
    Mq = np.empty((7, 7))
    unpack(plant, layout, q, qd, h, Mq)
    Mt, ht = Mq, h
    if S[S_MODEL] > 0.5:
        Mt, ht = np.empty((7, 7)), np.empty(7)
        unpack(told, layout, np.empty(7), np.empty(7), ht, Mt)
    tau = substep(
        P, S, X, F, REF[REF_Q], REF[REF_QD], REF[REF_QDD], ahead_s, lo, hi, q, qd, Mq, h, Mt, ht
    )
    if layout == LAYOUT_RAIL:  # the rail is PyBullet's joint 0
        return tau[6], tau[0], tau[1], tau[2], tau[3], tau[4], tau[5]
    return tau[0], tau[1], tau[2], tau[3], tau[4], tau[5], tau[6]
