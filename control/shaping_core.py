"""The joint shaper's period, compiled: :class:`control.shaping.JointShaper`'s arithmetic
in one call a period (the Python it replaced cost 0.1-0.3 ms of a 7.1 ms period in
lockstep, on every period of every run), the same to the bit: CPython's own
``math.remainder`` (numba has none), and ``min``/``max`` that keep the first of equals as
Python's do (a signed zero stays as Python leaves it).

The state is one array of rows (:data:`S_LO` ..) by joint, and the peaks one of two cells
(:data:`P_ACCEL`, :data:`P_SPEED`)."""

from __future__ import annotations

import math

import numpy as np
from numba import boolean as b1
from numba import float64 as f8
from numba import njit, types, void

__all__ = [
    "P_ACCEL",
    "P_SPEED",
    "S_AMAX",
    "S_HI",
    "S_LO",
    "S_Q",
    "S_ROWS",
    "S_TARGET",
    "S_V",
    "S_VMAX",
    "remainder",
    "shape_step",
    "stop_step",
]

S_LO, S_HI, S_VMAX, S_AMAX, S_Q, S_V, S_TARGET = range(7)
S_ROWS = 7
P_ACCEL, P_SPEED = 0, 1
_TWO_PI = 2.0 * math.pi

M = f8[:, ::1]
A = f8[::1]
R = types.Array(f8, 1, "A", readonly=True)


@njit(f8(f8, f8), cache=True)
def _max(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``a`` unless ``b`` is greater."""
    return b if b > a else a


@njit(f8(f8, f8), cache=True)
def _min(a: float, b: float) -> float:
    """Python's ``min(a, b)``: ``a`` unless ``b`` is less."""
    return b if b < a else a


@njit(f8(f8, f8), cache=True)
def remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` for finite x and y != 0, as CPython computes it: x less the
    nearest multiple of y (halfway: the even one), exact."""
    absx, absy = abs(x), abs(y)
    m = np.fmod(absx, absy)
    c = absy - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * np.fmod(0.5 * (absx - m), absy)
    return math.copysign(1.0, x) * r


@njit(f8(f8, f8, f8), cache=True)
def _stoppable(a_max: float, dt: float, d: float) -> float:
    """The largest speed from which a joint stops within distance d [rad], slowing by at
    most ``a_max`` each period (see :meth:`control.shaping.JointShaper._stoppable`)."""
    a_dt = a_max * dt
    D = _max(d, 0.0) / (a_dt * dt)
    n = math.floor((math.sqrt(1.0 + 8.0 * D) - 1.0) / 2.0)
    return a_dt * _min(n + 1.0, (D + 0.5 * n * (n + 1)) / (n + 1))


@njit(void(M, A, types.int64, f8, f8), cache=True)
def _move(S, P, j: int, v: float, dt: float) -> None:
    """Joint j towards speed v for one period (see :meth:`JointShaper._move`)."""
    a = S[S_AMAX, j]
    vmax = S[S_VMAX, j]
    q0, v0 = S[S_Q, j], S[S_V, j]
    v = _min(_max(v, -vmax), vmax)
    v = _min(v, _stoppable(a, dt, S[S_HI, j] - q0))
    v = _max(v, -_stoppable(a, dt, q0 - S[S_LO, j]))
    v = _min(_max(v, v0 - a * dt), v0 + a * dt)
    q = _min(_max(q0 + v * dt, S[S_LO, j]), S[S_HI, j])
    v = (q - q0) / dt  # as moved
    P[P_ACCEL] = _max(P[P_ACCEL], abs(v - v0) / (a * dt))
    P[P_SPEED] = _max(P[P_SPEED], abs(v) / vmax)
    S[S_V, j], S[S_Q, j] = v, q


@njit(b1(M, A, R, f8), cache=True)
def shape_step(S, P, q_ref, dt: float) -> bool:
    """One period's command for the references ``q_ref`` [rad], into ``S[S_Q]``; returns
    whether it differs from the references (see :meth:`JointShaper.step`)."""
    changed = False
    for j in range(q_ref.shape[0]):
        ref = q_ref[j]
        q0 = S[S_Q, j]
        target = q0 + remainder(ref - q0, _TWO_PI)
        target = _min(_max(target, S[S_LO, j]), S[S_HI, j])
        v_ref = (target - S[S_TARGET, j]) / dt
        lag = S[S_TARGET, j] - q0
        catch_up = math.copysign(_min(_stoppable(S[S_AMAX, j], dt, abs(lag)), abs(lag) / dt), lag)
        v = _min(_max(v_ref + catch_up, -S[S_VMAX, j]), S[S_VMAX, j])
        S[S_TARGET, j] = target
        _move(S, P, j, v, dt)
        changed = changed or abs(remainder(ref - S[S_Q, j], _TWO_PI)) > 1e-9
    return changed


@njit(void(M, A, f8), cache=True)
def stop_step(S, P, dt: float) -> None:
    """One period of the decelerating stop (see :meth:`JointShaper.stop_step`)."""
    n = S.shape[1]
    t_stop = abs(S[S_V, 0]) / S[S_AMAX, 0]
    for j in range(1, n):
        t_stop = _max(t_stop, abs(S[S_V, j]) / S[S_AMAX, j])
    for j in range(n):
        v = S[S_V, j]
        _move(S, P, j, 0.0 if t_stop <= dt else v * (1.0 - dt / t_stop), dt)
    for j in range(n):
        S[S_TARGET, j] = S[S_Q, j]
