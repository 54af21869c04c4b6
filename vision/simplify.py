"""A closed contour simplified (Douglas-Peucker), as GEOS simplifies a polygon's ring.

``shapely.simplify(polygon, tol, preserve_topology=False)`` of a contour of a point per
pixel spends most of its time building the polygon of every point and walking it in
GEOS; the same walk compiled over the bare coordinates keeps the same points (GEOS
3.14's ``DouglasPeuckerLineSimplifier``, its point-to-segment distance step for step,
and its last step on a ring: the start point dropped too where it lies within the
tolerance of the line past it), so only the few points kept become a polygon. Whether
that polygon is valid is proven here too where it can be (a short ring whose sides
certainly neither cross nor touch), so GEOS's validity test runs only where it cannot.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

__all__ = []

_F8C = types.Array(types.float64, 2, "C", readonly=True)


def ring_kept(pts: np.ndarray, tol: float) -> np.ndarray:
    """The closed ring (first point = last) that GEOS's Douglas-Peucker simplification
    keeps of the ring through ``pts`` (N, 2: closed by its first point unless it is
    already), within ``tol``. A ring left with fewer than four points is GEOS's line (its
    polygon empty): the caller asks GEOS about it."""
    p = np.ascontiguousarray(pts, dtype=np.float64)
    if len(p) and not (p[0, 0] == p[-1, 0] and p[0, 1] == p[-1, 1]):
        p = np.vstack([p, p[:1]])
    return p[_kept(p, float(tol))]


@njit(types.float64(*(types.float64,) * 6), cache=True)
def _to_segment(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """GEOS's ``Distance::pointToSegment`` of (px, py) to the segment a-b."""
    if ax == bx and ay == by:
        return np.sqrt((px - ax) * (px - ax) + (py - ay) * (py - ay))
    len2 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay)
    r = ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / len2
    if r <= 0.0:
        return np.sqrt((px - ax) * (px - ax) + (py - ay) * (py - ay))
    if r >= 1.0:
        return np.sqrt((px - bx) * (px - bx) + (py - by) * (py - by))
    s = ((ay - py) * (bx - ax) - (ax - px) * (by - ay)) / len2
    return abs(s) * np.sqrt(len2)


@njit(types.Array(types.intp, 1, "C")(_F8C, types.float64), cache=True)
def _kept(p, tol):  # pragma: no cover - compiled
    """The indices of the points the simplification keeps of the closed ring ``p``."""
    n = p.shape[0]
    use = np.ones(n, np.bool_)
    if n < 3:
        return np.arange(n)
    # (GEOS recurses; each section's points are its own, so a stack gives the same)
    todo = np.empty((n, 2), np.intp)
    todo[0, 0], todo[0, 1] = 0, n - 1
    top = 1
    while top > 0:
        top -= 1
        i, j = todo[top, 0], todo[top, 1]
        if i + 1 == j:
            continue
        worst, at = -1.0, i
        for k in range(i + 1, j):
            d = _to_segment(p[k, 0], p[k, 1], p[i, 0], p[i, 1], p[j, 0], p[j, 1])
            if d > worst:
                worst, at = d, k
        if worst <= tol:
            use[i + 1 : j] = False
        else:
            todo[top, 0], todo[top, 1] = i, at
            todo[top + 1, 0], todo[top + 1, 1] = at, j
            top += 2
    kept = np.flatnonzero(use)
    m = kept.size
    if m > 3:  # (a ring of more than LinearRing::MINIMUM_VALID_SIZE points)
        a, b, c = kept[m - 2], kept[1], kept[0]
        if _to_segment(p[c, 0], p[c, 1], p[a, 0], p[a, 1], p[b, 0], p[b, 1]) <= tol:
            out = np.empty(m - 1, np.intp)
            out[: m - 2] = kept[1 : m - 1]
            out[m - 2] = kept[1]
            return out
    return kept


_MOST_TESTED = 400  # (a ring of more points is left to GEOS: the test below is quadratic)
_ORIENT_ERR = 1e-15  # (Shewchuk's bound on the orientation's rounding, 3.3e-16, and more)


def proven_simple(ring: np.ndarray) -> bool:
    """Whether the closed ring (first point = last, (N, 2)) is certainly a simple polygon's:
    no turn straight or back (nor a point repeated), no two sides that are not neighbours
    crossing or touching, every orientation on the way decided beyond its rounding.
    True only where ``shapely.is_valid`` of its polygon is True; False where that is not
    known (a near touch, a ring of more than 400 points): ask GEOS then."""
    return bool(_proven_simple(np.ascontiguousarray(ring, dtype=np.float64)))


@njit(types.int64(*(types.float64,) * 6), cache=True)
def _turn(ax, ay, bx, by, cx, cy):  # pragma: no cover - compiled
    """The orientation of a, b, c: 1 counter-clockwise, -1 clockwise, 0 where the rounding
    could decide it (or a NaN)."""
    left = (ax - cx) * (by - cy)
    right = (ay - cy) * (bx - cx)
    det = left - right
    err = _ORIENT_ERR * (abs(left) + abs(right))
    if det > err:
        return 1
    if -det > err:
        return -1
    return 0


@njit(types.boolean(_F8C), cache=True)
def _proven_simple(p):  # pragma: no cover - compiled
    """:func:`proven_simple`."""
    n = p.shape[0] - 1
    if n < 3 or n > _MOST_TESTED:
        return False
    for i in range(n):  # (neighbouring sides meet only at their corner)
        h = i - 1 if i > 0 else n - 1
        if _turn(p[h, 0], p[h, 1], p[i, 0], p[i, 1], p[i + 1, 0], p[i + 1, 1]) == 0:
            return False
    for i in range(n):
        ax, ay, bx, by = p[i, 0], p[i, 1], p[i + 1, 0], p[i + 1, 1]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # (neighbours through the first point)
            cx, cy, dx, dy = p[j, 0], p[j, 1], p[j + 1, 0], p[j + 1, 1]
            if (
                max(ax, bx) < min(cx, dx)
                or max(cx, dx) < min(ax, bx)
                or max(ay, by) < min(cy, dy)
                or max(cy, dy) < min(ay, by)
            ):
                continue  # (their boxes apart: exact)
            t1, t2 = _turn(cx, cy, dx, dy, ax, ay), _turn(cx, cy, dx, dy, bx, by)
            t3, t4 = _turn(ax, ay, bx, by, cx, cy), _turn(ax, ay, bx, by, dx, dy)
            if t1 == 0 or t2 == 0 or t3 == 0 or t4 == 0:
                return False  # (a touch, or too near to tell)
            if t1 != t2 and t3 != t4:
                return False  # (crossing)
    return True
