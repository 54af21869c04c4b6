"""The dynamic programme under :mod:`control.q7_plan`: over stations, q7 nodes and q7's
velocity (indices: a station's travel is the sum of its two end velocities, the velocity
changes by at most ``A`` a station), two passes: the greatest worst headroom of a way
from the start (max-min), then the least cost among the ways that keep it (the headroom
short of the cap squared, at :data:`SHORT` a unit, and the travel, a start or reversal
counted besides). Compiled at import.
"""

from __future__ import annotations

import numpy as np
from numba import boolean as b1
from numba import float64 as f8
from numba import int8 as i1
from numba import int64 as i8
from numba import njit, types, void

__all__ = ["EVENT", "SHORT", "PlanWork", "programme"]

_TIE = 1e-9  # headrooms this close count as equal (the first objective's ties)
SHORT = 1e6
"""A unit of headroom short of the cap at one station, squared, in grid steps of travel."""
EVENT = -1.0
"""The headroom of a node, or a step between stations, where an event would begin (a
joint at its limit, a singularity entered, a joint wrapping): below any without one
(-m >= -(1 - J_ith))."""


class PlanWork:
    """The programme's tables (K x G x velocities, megabytes each), kept from one plan to
    the next by whoever plans again and again (a case's planner): fresh ones each plan
    cost their pages' first touch, as much as the programme's own work. One planner at a
    time uses one."""

    def __init__(self) -> None:
        self._best = np.empty(0)
        self._cost = np.empty(0)
        self._pred = np.empty(0, dtype=np.int8)

    def tables(self, K: int, G: int, W: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """best, cost (float) and pred (int8) of shape (K, G, W), contents undefined."""
        n = K * G * W
        if self._best.size < n:
            grown = int(n * 1.25)
            self._best, self._cost = np.empty(grown), np.empty(grown)
            self._pred = np.empty(grown, dtype=np.int8)
        shape = (K, G, W)
        return (
            self._best[:n].reshape(shape),
            self._cost[:n].reshape(shape),
            self._pred[:n].reshape(shape),
        )


def programme(H, j0, u0, U, A, reversal, at_rest=True, wraps=None, work=None):
    """The two passes of the programme over headroom ``H`` (K, G) capped: the best
    worst headroom, then the least cost among the paths that reach it. ``wraps`` (K, G):
    at each station, how many of the edges between neighbouring nodes up to each a joint
    wraps across (a step that crosses one has :data:`EVENT`'s headroom); ``work``: the
    :class:`PlanWork` to keep the tables in (None: new ones). Returns the stations' node
    and velocity indices and whether the ending asked for was reachable."""
    H = np.ascontiguousarray(H, dtype=float)
    K, G = H.shape
    wraps = np.zeros((K, G), dtype=np.int64) if wraps is None else np.ascontiguousarray(wraps)
    rest = K - 2 if at_rest and K >= 3 else K  # (the last stretch at rest: see plan_q7)
    best, cost, pred = (work or PlanWork()).tables(K, G, 2 * U + 1)
    _bottleneck(H, wraps, j0, u0, U, A, rest, best)
    end = best[K - 1, :, U] if at_rest else best[K - 1].max(axis=1)
    if not (end > -np.inf).any() or end.max() < -1e308:
        return np.full(K, j0), np.zeros(K, dtype=np.int64), False
    floor = min(end.max() - _TIE, H.max())  # (the first objective's value, held)
    _cheapest(H, wraps, best, floor, H.max(), j0, u0, U, A, float(reversal), rest, cost, pred)
    last = cost[K - 1, :, U] if at_rest else cost[K - 1].min(axis=1)
    jK = int(np.argmin(last))
    uK = U if at_rest else int(np.argmin(cost[K - 1, jK]))
    if not np.isfinite(cost[K - 1, jK, uK]):
        return np.full(K, j0), np.zeros(K, dtype=np.int64), False
    js, us = _back(pred, jK, uK, U)
    return js, us - U, True


@njit(b1(i8, i8, i8, i8), cache=True, nogil=True)
def _turn_inside(j, u, un, G):  # pragma: no cover (compiled)
    """Whether q7 stays on the grid's range where it turns between two stations (its
    velocity changes sign: the turning point lies beyond both ends)."""
    if u == 0 or un == 0 or (u > 0) == (un > 0):
        return True
    # with velocities u and un (in steps of 2h / tau) at the ends, q7 turns u^2 / (u - un)
    # grid steps beyond station k's node, in u's direction
    beyond = u * u / abs(u - un)
    at = j + beyond if u > 0 else j - beyond
    return 0.0 <= at <= G - 1


_H2 = types.Array(f8, 2, "C", readonly=True)


@njit(types.UniTuple(i8, 2)(i8, i8, i8, i8), cache=True, nogil=True)
def _band(j0, k, U, G):  # pragma: no cover (compiled)
    """The nodes [lo, hi) a way from node j0 can be at by station k (a station's travel
    is two velocities of U steps at most)."""
    return max(0, j0 - 2 * U * k), min(G, j0 + 2 * U * k + 1)


_W2 = types.Array(i8, 2, "C", readonly=True)


@njit(f8(_H2, _W2, i8, i8, i8), cache=True, nogil=True)
def _arrive(H, wraps, k, j, jn):  # pragma: no cover (compiled)
    """The headroom of the step from node j at station k to node jn at the next: the
    node's, or :data:`EVENT`'s where a joint wraps between j and jn at station k."""
    lo, hi = (j, jn) if j < jn else (jn, j)
    h = H[k + 1, jn]
    if wraps[k, hi] != wraps[k, lo] and h > EVENT:
        return EVENT
    return h


@njit(void(_H2, _W2, i8, i8, i8, i8, i8, f8[:, :, ::1]), cache=True, nogil=True)
def _bottleneck(H, wraps, j0, u0, U, A, rest, best):  # pragma: no cover (compiled)
    """best[k, j, u + U]: the greatest worst headroom of a way from the start to node j
    at station k moving at velocity index u, the start's own aside (-inf: none); from
    station ``rest`` on, at rest."""
    K, G = H.shape
    W = 2 * U + 1
    # (set where a way can be: the band about the start; its contents come undefined)
    best[0] = -np.inf
    best[0, j0, u0 + U] = np.inf  # (the start is where the axis is: it does not count)
    lo1, hi1 = 0, G
    for k in range(K - 1):
        lo, hi = _band(j0, k, U, G)
        lo1, hi1 = _band(j0, k + 1, U, G)
        best[k + 1, lo1:hi1] = -np.inf
        for j in range(lo, hi):
            for ui in range(W):
                b = best[k, j, ui]
                if b == -np.inf:
                    continue
                u = ui - U
                for un in range(max(-U, u - A), min(U, u + A) + 1):
                    jn = j + u + un
                    if jn < 0 or jn >= G or not _turn_inside(j, u, un, G):
                        continue
                    if k + 1 >= rest and un != 0:
                        continue
                    v = min(b, _arrive(H, wraps, k, j, jn))
                    if v > best[k + 1, jn, un + U]:
                        best[k + 1, jn, un + U] = v
    best[K - 1, :lo1] = -np.inf  # (the last station's whole row is read)
    best[K - 1, hi1:] = -np.inf


@njit(
    void(
        _H2,
        _W2,
        types.Array(f8, 3, "C", readonly=True),
        f8,
        f8,
        i8,
        i8,
        i8,
        i8,
        f8,
        i8,
        f8[:, :, ::1],
        i1[:, :, ::1],
    ),
    cache=True,
    nogil=True,
)
def _cheapest(  # pragma: no cover (compiled)
    H, wraps, best, floor, cap, j0, u0, U, A, reversal, rest, cost, pred
):
    """cost[k, j, u + U]: the least cost of a way to node j at station k at velocity u
    through steps of headroom ``floor`` at least: each one's headroom short of ``cap``
    (H is capped), at :data:`SHORT` grid steps a unit, and the travel in grid steps, a
    start or a reversal counted as ``reversal`` steps besides; at rest from station
    ``rest`` on; pred: the velocity index it came from. The states the first pass
    (``best``) reached only below ``floor`` are passed by (no way on from them keeps it)."""
    K, G = H.shape
    W = 2 * U + 1
    # cost: set in the band about the start, as best; pred: read along a way found only
    cost[0] = np.inf
    cost[0, j0, u0 + U] = 0.0  # (the start is where the axis is, allowed or not)
    lo1, hi1 = 0, G
    for k in range(K - 1):
        lo, hi = _band(j0, k, U, G)
        lo1, hi1 = _band(j0, k + 1, U, G)
        cost[k + 1, lo1:hi1] = np.inf
        for j in range(lo, hi):
            for ui in range(W):
                c = cost[k, j, ui]
                if c == np.inf or best[k, j, ui] < floor:
                    continue
                u = ui - U
                for un in range(max(-U, u - A), min(U, u + A) + 1):
                    jn = j + u + un
                    if jn < 0 or jn >= G:
                        continue
                    h = _arrive(H, wraps, k, j, jn)
                    if h < floor:
                        continue
                    if not _turn_inside(j, u, un, G) or (k + 1 >= rest and un != 0):
                        continue
                    short = cap - h
                    step = abs(u + un) * 1.0 + SHORT * short * short
                    if un != 0 and (u == 0 or (u > 0) != (un > 0)):
                        step += reversal
                    v = c + step
                    if v < cost[k + 1, jn, un + U]:
                        cost[k + 1, jn, un + U] = v
                        pred[k + 1, jn, un + U] = ui
    cost[K - 1, :lo1] = np.inf  # (the last station's whole row is read)
    cost[K - 1, hi1:] = np.inf


@njit(
    types.UniTuple(i8[::1], 2)(types.Array(i1, 3, "C", readonly=True), i8, i8, i8),
    cache=True,
    nogil=True,
)
def _back(pred, jK, uK, U):  # pragma: no cover (compiled)
    """The way back from node jK at velocity index uK (with its offset U) at the last
    station: the node and velocity index (offset) at each station."""
    K = pred.shape[0]
    js = np.empty(K, dtype=np.int64)
    us = np.empty(K, dtype=np.int64)
    j, ui = jK, uK
    for k in range(K - 1, -1, -1):
        js[k], us[k] = j, ui
        if k == 0:
            break
        up = int(pred[k, j, ui])
        j = j - (up - U) - (ui - U)
        ui = up
    return js, us
