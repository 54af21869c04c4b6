"""The forward kinematics' compiled kernels: the arm's joint points and the tool's point
and frame from the joints (SPEC section 2), in the arrays the IK's kernels share."""

from __future__ import annotations

import math

import numpy as np
from numba import float64 as f8
from numba import njit, types

from control import ik_core

A, M = f8[:], f8[:, :]  # the kernels' arrays: float64 of any layout (R: read only)

__all__ = ["R", "tool_frame", "tool_point"]


R = types.Array(f8, 1, "A", readonly=True)


@njit(A(R, R), cache=True)
def _cross(x, y):
    return np.array(
        [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]
    )


@njit(M(f8, f8, f8, f8, f8, R), cache=True)
def _fk_points(L1, L2, L3, L4, d23, q):
    """The FK's arithmetic, compiled: rows r, a, b, wrist, elbow of a (5, 3) array.

    With u the upper arm's direction, f the forearm's (the wrist axis), n its normal
    in the arm plane and e2 the joint-2 axis: elbow = (0, 0, L1) + L2 u, wrist = elbow
    + d23 n + L3 f, e5 = c4 n + s4 e2, a = c5 f + s5 (e5 x f), b = c6 e5 + s6 (a x e5)."""
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
    s4, c4 = math.sin(q[3]), math.cos(q[3])
    s5, c5 = math.sin(q[4]), math.cos(q[4])
    s6, c6 = math.sin(q[5]), math.cos(q[5])
    u = np.array([-s1 * c2, c1 * c2, s2])
    f = np.array([-s1 * c23, c1 * c23, s23])
    n = np.array([s1 * s23, -c1 * s23, c23])
    e2 = np.array([c1, s1, 0.0])
    out = np.empty((5, 3))
    out[4] = L2 * u
    out[4, 2] += L1
    out[3] = out[4] + d23 * n + L3 * f
    e5 = c4 * n + s4 * e2
    a = c5 * f + s5 * _cross(e5, f)
    out[1] = a
    out[2] = c6 * e5 + s6 * _cross(a, e5)
    out[0] = out[3] + L4 * a
    return out


@njit(types.UniTuple(f8, 3)(R, R, types.int64), cache=True)
def tool_point(G, q, start):
    """The tool centre point [m] in the base frame at the joint angles
    ``q[start:start + 6]`` (a plant's readings, say), ``G`` the arm's ``ik_array``:
    :func:`fk`'s r, for a run's period (one call, no arrays returned)."""
    L1, L2, L3, L4, d23 = (
        G[ik_core.G_L1],
        G[ik_core.G_L2],
        G[ik_core.G_L3],
        G[ik_core.G_L4],
        G[ik_core.G_D23],
    )
    p = _fk_points(L1, L2, L3, L4, d23, q[start : start + 6])
    return p[0, 0], p[0, 1], p[0, 2]


@njit(M(R, R), cache=True)
def tool_frame(G, q):
    """The tool's frame at the joint angles ``q`` (6,), ``G`` the arm's ``ik_array``:
    rows r, a, b and a x b of a (4, 3) array, :func:`fk`'s frame for a period's
    comparison (no checks, one call)."""
    p = _fk_points(
        G[ik_core.G_L1], G[ik_core.G_L2], G[ik_core.G_L3], G[ik_core.G_L4], G[ik_core.G_D23], q
    )
    out = np.empty((4, 3))
    out[0:3] = p[0:3]
    out[3] = _cross(p[1], p[2])
    return out
