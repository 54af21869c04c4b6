"""The headroom of every node of the q7 plan's grid (:mod:`control.q7_plan`): at each
station and q7 node, -m = -max_i (J_i - J_ith) of the indicators (SPEC sections 3 and 4)
from the compiled ``ik_batch``; where an event would begin (a joint at its limit, a
singularity entered, a joint wrapping between stations) :data:`control.q7_programme.EVENT`;
and the wraps between neighbouring nodes a step of the plan may cross.
"""

from __future__ import annotations

import math

import numpy as np
from numba import boolean as b1
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types, void

from control import core
from control.cycle import AxisScheme
from control.events import EventSettings
from control.ik_batch import ik_batch
from control.indicators import Thresholds, limits_array
from control.kinematics import ArmGeometry
from control.limits import JointLimits
from control.q7_programme import EVENT

__all__ = ["BLOCKED", "headroom_grid"]

BLOCKED = -1e9
"""A node's headroom where the arm has no pose (unreachable, singular) or that no way
from the start reaches."""
_STEP_RAD = 0.5 * math.pi  # a joint's step between stations that is no motion (a wrap)


def headroom_grid(
    geom: ArmGeometry,
    limits: JointLimits,
    config: tuple[int, int, int],
    thresholds: Thresholds,
    scheme: AxisScheme,
    r: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    q7_nodes: np.ndarray,
    events: EventSettings | None = None,
    reach: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """-m at every station (poses ``r``, ``a``, ``b`` (K, 3) in the path frame) and every
    q7 of ``q7_nodes`` (G,): (K, G); where the arm has no pose, a large negative; where
    it would meet an event (``events``' levels: a joint at its limit, a singularity
    entered) :data:`control.q7_programme.EVENT`, below every node without one; and at
    each station the count of wraps between neighbouring nodes up to each node (K, G).
    ``reach`` (the start's node, the nodes a station at most): only the nodes a way from
    the start can reach are solved (the others are left unreachable)."""
    K, G = len(r), len(q7_nodes)
    q7_nodes = np.asarray(q7_nodes, dtype=float)
    k = np.arange(K)
    if reach is None:
        lo, hi = np.zeros(K, dtype=np.int64), np.full(K, G - 1, dtype=np.int64)
    else:  # (station k: the start's node +- k + 1 steps of reach: the nodes a way can be
        # at, and those the next station's can be, for the wraps between the two)
        j0, step = reach
        lo, hi = np.maximum(0, j0 - (k + 1) * step), np.minimum(G - 1, j0 + (k + 1) * step)
    width = hi - lo + 1
    offset = np.concatenate([[0], np.cumsum(width)[:-1]])
    lo, width, offset = (np.ascontiguousarray(x, dtype=np.int64) for x in (lo, width, offset))
    # the band's poses in the base frame, station by station, node by node
    M = int(width.sum())
    rb, ab, bb = np.empty((M, 3)), np.empty((M, 3)), np.empty((M, 3))
    _band_poses(
        np.ascontiguousarray(scheme.to_base(np.asarray(r, dtype=float), 0.0)),
        np.ascontiguousarray(scheme.rotate(np.asarray(a, dtype=float))),
        np.ascontiguousarray(scheme.rotate(np.asarray(b, dtype=float))),
        np.ascontiguousarray(scheme.sign * q7_nodes[:, None] * np.asarray(scheme.direction)),
        lo,
        width,
        offset,
        rb,
        ab,
        bb,
    )
    sol = ik_batch(geom, rb, ab, bb, config)
    ev = events or EventSettings()
    # J1 where the joint of the narrowest range is within the detector's tolerance of a limit
    span = min(top - bottom for bottom, top in zip(limits.lower, limits.upper, strict=True))
    levels = np.array([1.0 - 2.0 * ev.limit_tol_rad / span, ev.shoulder_J2, ev.wrist_J3])
    out = np.full((K, G), BLOCKED)
    wraps = np.empty((K, G), dtype=np.int64)
    _headroom(
        geom.ik_array,
        limits_array(geom, limits),
        np.asarray(thresholds.as_tuple(), dtype=float),
        levels,
        sol.q,
        q7_nodes,
        sol.valid,
        lo,
        width,
        offset,
        out,
        wraps,
    )
    return out, wraps


_I1 = types.Array(i8, 1, "C", readonly=True)
_P2 = types.Array(f8, 2, "C", readonly=True)


@njit(
    void(_P2, _P2, _P2, _P2, _I1, _I1, _I1, f8[:, ::1], f8[:, ::1], f8[:, ::1]),
    cache=True,
    nogil=True,
)
def _band_poses(r, a, b, shift, lo, width, offset, rb, ab, bb):  # pragma: no cover
    """Station k's poses (``r``, ``a``, ``b`` in the base frame at q7 = 0) at each of its
    nodes ``lo[k]`` on (the base moved by ``shift`` of that node), from row
    ``offset[k]``."""
    for k in range(len(lo)):
        for c in range(width[k]):
            i, j = offset[k] + c, lo[k] + c
            for d in range(3):
                rb[i, d] = r[k, d] + shift[j, d]
                ab[i, d] = a[k, d]
                bb[i, d] = b[k, d]


@njit(
    void(
        types.Array(f8, 1, "A", readonly=True),
        types.Array(f8, 2, "A", readonly=True),
        types.Array(f8, 1, "A", readonly=True),
        types.Array(f8, 1, "A", readonly=True),
        types.Array(f8, 2, "A", readonly=True),
        types.Array(f8, 1, "A", readonly=True),
        types.Array(b1, 1, "A", readonly=True),
        _I1,
        _I1,
        _I1,
        f8[:, ::1],
        i8[:, ::1],
    ),
    cache=True,
    nogil=True,
)
def _headroom(G, LIM, T, EV, q, q7, valid, lo, width, offset, out, wraps):  # pragma: no cover
    """-max_i (J_i - J_ith) of each solve (station k's nodes ``lo[k]`` on, ``width[k]`` of
    them, from row ``offset[k]`` of ``q``; the indicators of
    :func:`control.core.indicators`), into ``out`` (K, G);
    :data:`control.q7_programme.EVENT` where J1..J3 reach the events' levels ``EV``, or
    where a joint steps by more than :data:`_STEP_RAD` from the station before at the
    same q7 (it wrapped through its limit at +-pi, or flipped round a singularity,
    between the two: the stations alone would not show it); ``wraps[k, j]``: how many
    such steps there are between neighbouring nodes of station k up to node j (a step
    of the plan across one wraps)."""
    K, n = out.shape
    J = np.empty(4)
    for k in range(K):
        count = 0
        for j in range(lo[k]):
            wraps[k, j] = 0
        for c in range(width[k]):
            i, j = offset[k] + c, lo[k] + c
            if c > 0 and valid[i] and valid[i - 1]:
                for d in range(6):
                    if abs(q[i, d] - q[i - 1, d]) > _STEP_RAD:
                        count += 1
                        break
            wraps[k, j] = count
            if not valid[i]:
                continue
            core.indicators(G, LIM, q[i], q7[j], True, -1.0, J)
            if J[0] >= EV[0] or J[1] >= EV[1] or J[2] >= EV[2]:
                out[k, j] = EVENT
                continue
            m = max(max(J[0] - T[0], J[1] - T[1]), max(J[2] - T[2], J[3] - T[3]))
            out[k, j] = -m
            if k > 0 and lo[k - 1] <= j < lo[k - 1] + width[k - 1]:
                up = offset[k - 1] + j - lo[k - 1]
                if valid[up]:
                    for d in range(6):
                        if abs(q[i, d] - q[up, d]) > _STEP_RAD:
                            out[k, j] = EVENT
                            break
        for j in range(lo[k] + width[k], n):
            wraps[k, j] = count
