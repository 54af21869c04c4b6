"""A contour's splines for the tool path: its closed cubic spline (the knots' tangents
periodic), the headings smoothed along it, the polyline's distances, and the arcs fitted
to it within a tolerance."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree

from vision.contours import VisionError

_F8C = types.Array(types.float64, 2, "C", readonly=True)

__all__ = ["contour_spline", "periodic_slopes", "polyline_distances"]


def _start_at(ring: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The closed ring (last point = first) begun at its point nearest ``point``."""
    a, b = ring[:-1], ring[1:]
    d = b - a
    u = np.clip(
        np.einsum("ij,ij->i", point - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-30), 0, 1
    )
    foot = a + u[:, None] * d
    k = int(np.argmin(np.linalg.norm(foot - point, axis=1)))
    start = foot[k]
    body = np.vstack([[start], ring[k + 1 : -1], ring[: k + 1]])
    if np.linalg.norm(body[1] - start) < 1e-12:  # it fell on a vertex
        body = body[1:]
    return np.vstack([body, body[:1]])


def _arc(ring: np.ndarray) -> np.ndarray:
    """The polyline's arc length at each of its points, from 0 at the first."""
    return _arc_of(np.ascontiguousarray(ring, dtype=np.float64))


@njit(types.float64[::1](_F8C), cache=True)
def _arc_of(p):  # pragma: no cover - compiled
    """``np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])``,
    step for step (each step's squares summed in order, the root, the running sum): one
    call, not eight."""
    n, d = p.shape
    if n == 0:  # (numpy's: a lone 0)
        return np.zeros(1)
    out = np.empty(n)
    out[0] = acc = 0.0
    for i in range(1, n):
        sq = 0.0
        for k in range(d):
            e = p[i, k] - p[i - 1, k]
            sq += e * e
        acc += np.sqrt(sq)
        out[i] = acc
    return out


def _closed_spline(ring: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots at the ring's arc lengths ``u`` (from 0 to its length: the last closes it),
    and the unit tangents there of the periodic cubic spline through them."""
    ring = np.ascontiguousarray(ring, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    if len(u) < 4:  # (two pieces or fewer: numpy's steps, the slopes solved densely)
        s = _arc(ring)
        knots = np.column_stack([np.interp(u, s, ring[:, k]) for k in range(2)])
        knots[-1] = knots[0]
        d = periodic_slopes(u, knots)
        return knots[:-1], d / np.linalg.norm(d, axis=1, keepdims=True)
    return _spline_at(ring, _arc_of(ring), u)


def _even_spline(ring: np.ndarray, pieces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``pieces`` arc lengths evenly along the ring (``np.linspace`` from 0 to its length,
    ``pieces`` + 1 of them), and :func:`_closed_spline`'s knots and tangents there, in
    one compiled call (``pieces`` of at least 3)."""
    return _even_spline_of(np.ascontiguousarray(ring, dtype=np.float64), pieces)


def periodic_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The first derivatives at ``x[:-1]`` of the periodic cubic spline (C2) through the
    points ``y`` (N + 1, D) at the increasing ``x`` (N + 1,), ``y[-1]`` equal to ``y[0]``:
    scipy's ``CubicSpline(x, y, bc_type="periodic")(x[:-1], 1)``, from the cyclic system
    of the knots' second derivatives M, h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i]
    M[i+1] = 6 (slope[i] - slope[i-1]), solved as a tridiagonal system with one
    correction for its two corners (Sherman-Morrison; diagonally dominant, so no
    pivoting), compiled: a path's few dozen knots in microseconds."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    if len(x) < 4:  # (two pieces or fewer: the corners fall on the band; solved densely)
        return _periodic_slopes_dense(x, y)
    return _periodic_slopes(x, y)


def _periodic_slopes_dense(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    h = np.diff(x)
    slope = np.diff(y, axis=0) / h[:, None]
    n = len(h)
    prev = np.roll(h, 1)  # h[i-1]
    a = np.zeros((n, n))
    i = np.arange(n)
    a[i, i] = 2.0 * (prev + h)
    a[i, (i - 1) % n] += prev
    a[i, (i + 1) % n] += h
    m = np.linalg.solve(a, 6.0 * (slope - np.roll(slope, 1, axis=0)))
    return slope - h[:, None] * (2.0 * m + np.roll(m, -1, axis=0)) / 6.0


_F8V = types.Array(types.float64, 1, "C", readonly=True)


@njit(types.float64[:, :](_F8V, _F8V, _F8V, _F8C), cache=True)
def _tridiagonal(sub, diag, sup, rhs):  # pragma: no cover - compiled
    """The solution of the tridiagonal system (``sub``[i] x[i-1] + ``diag``[i] x[i] +
    ``sup``[i] x[i+1] = ``rhs``[i], columns of ``rhs`` apart), by elimination."""
    n, d = rhs.shape
    c = np.empty(n)
    out = np.empty((n, d))
    beta = diag[0]
    c[0] = 0.0
    for k in range(d):
        out[0, k] = rhs[0, k] / beta
    for i in range(1, n):
        c[i] = sup[i - 1] / beta
        beta = diag[i] - sub[i] * c[i]
        for k in range(d):
            out[i, k] = (rhs[i, k] - sub[i] * out[i - 1, k]) / beta
    for i in range(n - 2, -1, -1):
        for k in range(d):
            out[i, k] -= c[i + 1] * out[i + 1, k]
    return out


@njit(types.float64[:, :](_F8V, _F8C), cache=True)
def _periodic_slopes(x, y):  # pragma: no cover - compiled
    """:func:`periodic_slopes` for three pieces or more."""
    n = x.size - 1
    d = y.shape[1]
    h = np.empty(n)
    slope = np.empty((n, d))
    for i in range(n):
        h[i] = x[i + 1] - x[i]
        for k in range(d):
            slope[i, k] = (y[i + 1, k] - y[i, k]) / h[i]
    sub = np.empty(n)
    diag = np.empty(n)
    sup = np.empty(n)
    rhs = np.empty((n, d))
    for i in range(n):
        prev = h[i - 1]  # (h[-1]: the last piece's, round the loop)
        sub[i], diag[i], sup[i] = prev, 2.0 * (prev + h[i]), h[i]
        for k in range(d):
            rhs[i, k] = 6.0 * (slope[i, k] - slope[i - 1, k])
    # the corners: row 0's sub (to column n-1) and row n-1's sup (to column 0)
    beta, alpha = sub[0], sup[n - 1]
    gamma = -diag[0]
    diag[0] -= gamma
    diag[n - 1] -= alpha * beta / gamma
    m = _tridiagonal(sub, diag, sup, rhs)
    u = np.zeros((n, 1))
    u[0, 0], u[n - 1, 0] = gamma, alpha
    z = _tridiagonal(sub, diag, sup, u)
    share = 1.0 + z[0, 0] + beta * z[n - 1, 0] / gamma
    for k in range(d):
        fact = (m[0, k] + beta * m[n - 1, k] / gamma) / share
        for i in range(n):
            m[i, k] -= fact * z[i, 0]
    out = np.empty((n, d))
    for i in range(n):
        nxt = i + 1 if i + 1 < n else 0
        for k in range(d):
            out[i, k] = slope[i, k] - h[i] * (2.0 * m[i, k] + m[nxt, k]) / 6.0
    return out


def _smoothed_headings(ring: np.ndarray, at: np.ndarray, turn_m: float) -> np.ndarray:
    """Unit headings (len(at), 2) of the closed counter-clockwise ``ring`` at arc lengths
    ``at``, the heading angle smoothed by a Gaussian of sigma ``turn_m / 4`` of arc
    length (round the ring: the angle less its steady 2 pi a lap is periodic)."""
    s = _arc(ring)
    total = s[-1]
    step = min(2e-4, turn_m / 40.0)
    n = max(16, math.ceil(total / step))
    fine_s = np.linspace(0.0, total, n + 1)
    fine = np.column_stack([np.interp(fine_s, s, ring[:, k]) for k in range(2)])
    d = np.diff(fine, axis=0)
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    mid = 0.5 * (fine_s[:-1] + fine_s[1:])
    lap = (theta[-1] - theta[0]) + np.angle(np.exp(1j * (theta[0] - theta[-1])))  # 2 pi
    wobble = theta - lap * mid / total
    smooth = gaussian_filter1d(wobble, sigma=turn_m / 4.0 / (total / n), mode="wrap")
    th = np.interp(at, mid, smooth, period=total) + lap * at / total
    return np.column_stack([np.cos(th), np.sin(th)])


def polyline_distances(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's (M, 2) distance to the polyline ``line`` (N, 2): to its nearest
    segment."""
    a, d = line[:-1], np.diff(line, axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-30)
    rel = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("mnk,nk->mn", rel, d) / dd, 0.0, 1.0)
    near = rel - t[..., None] * d[None, :, :]
    return np.sqrt(np.einsum("mnk,mnk->mn", near, near).min(axis=1))


def contour_spline(knots: np.ndarray, start_tangent: np.ndarray, step_m: float = 2e-4):
    """The closed contour in the plane as the program device makes it (control.path): a
    cubic spline in chord length through the knots and back to the first, leaving along
    ``start_tangent`` (zero: from straight above, the approach's), its far end natural;
    sampled every ``step_m`` or closer. Returns the samples (M, 2) and the knot interval
    of each."""
    closed = np.vstack([knots, knots[:1]])
    u = _arc(closed)
    t0 = np.asarray(start_tangent, dtype=float)[:2]
    n0 = np.linalg.norm(t0)
    t0 = t0 / n0 if n0 > 1e-12 else np.zeros(2)  # zero: the start comes from straight above
    spline = CubicSpline(u, closed, bc_type=((1, t0), (2, np.zeros(2))))
    per = np.maximum(2, np.ceil(np.diff(u) / step_m).astype(int))
    which = np.repeat(np.arange(len(per)), per)
    first = np.concatenate([[0], np.cumsum(per)[:-1]])
    frac = (np.arange(len(which)) - first[which]) / per[which]
    ui = u[which] + frac * np.diff(u)[which]
    return spline(np.append(ui, u[-1])), np.append(which, len(per) - 1)


def _distinct(u: np.ndarray, total: float, gap: float = 1e-6) -> np.ndarray:
    """Arc lengths in [0, total) sorted, none within ``gap`` of the one before or of the
    closing ``total`` (appended): no two knots on one point."""
    u = np.sort(u[(u >= 0.0) & (u < total - gap)])
    keep = np.concatenate([[True], np.diff(u) > gap])
    return np.append(u[keep], total)


def _fitted_arcs(ring: np.ndarray, tol: float, max_knots: int = 2000) -> np.ndarray:
    """Arc lengths of knots on the closed ring such that the program device's spline
    through them stays within ``tol`` of it: from a coarse even set and the ring's
    corners, a knot is added in each piece where the spline strays most, until none
    does (greedy: few, not provably the fewest)."""
    s = _arc(ring)
    total = s[-1]
    d = np.diff(ring, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * (heading - np.roll(heading, 1)))))
    corners = s[:-1][turn > math.radians(30.0)]
    # a corner wants knots close about it: the first guess has them (the loop adds more)
    near = np.concatenate([corners + h for h in (-2e-3, -0.5e-3, 0.0, 0.5e-3, 2e-3)])
    u = _distinct(np.concatenate([np.linspace(0.0, total, 9), near % total]), total)
    # The distances by nearest neighbours: the spline's samples to the ring resampled
    # every 20 um (at most 10 um more than to the ring itself: the fit errs on the safe
    # side), and the ring's vertices to the spline's two segments about their nearest
    # sample.
    step = 2e-5
    fine_s = np.linspace(0.0, total, max(2, math.ceil(total / step)) + 1)
    fine = np.column_stack([np.interp(fine_s, s, ring[:, k]) for k in range(2)])
    tree = cKDTree(fine)
    vertices = ring[:-1]
    for _ in range(60):
        knots, tangents = _closed_spline(ring, u)
        samples, which = contour_spline(knots, np.append(tangents[0], 0.0))
        there, nearest = tree.query(samples)
        _, ks = cKDTree(samples).query(vertices)
        lo = np.clip(ks - 1, 0, len(samples) - 3)
        back = np.full(len(vertices), np.inf)
        for off in range(2):  # the two segments about the nearest sample
            seg_a, seg_b = samples[lo + off], samples[lo + off + 1]
            dseg = seg_b - seg_a
            t = np.clip(
                np.einsum("ij,ij->i", vertices - seg_a, dseg)
                / np.maximum(np.einsum("ij,ij->i", dseg, dseg), 1e-30),
                0.0,
                1.0,
            )
            back = np.minimum(back, np.linalg.norm(vertices - seg_a - t[:, None] * dseg, axis=1))
        # per piece of the spline: its largest error either way, and where on the ring
        err = np.concatenate([there, back])
        piece = np.concatenate([which, which[ks]])
        where = np.concatenate([fine_s[nearest], s[:-1]])
        stray = err > tol
        if not stray.any():
            break
        order = np.lexsort((-err[stray], piece[stray]))  # by piece, the worst first
        p_sorted = piece[stray][order]
        first = np.concatenate([[True], p_sorted[1:] != p_sorted[:-1]])
        new = []
        for pc, at in zip(p_sorted[first], where[stray][order][first], strict=True):
            lo, hi = u[pc], u[pc + 1]
            if not lo + 1e-6 < at < hi - 1e-6:  # the worst at a knot: halve the piece
                at = 0.5 * (lo + hi)
            new.append(at)
        u = _distinct(np.concatenate([u, new]), total)
        if len(u) > max_knots:
            raise VisionError(
                f"no path within {tol * 1000:.3f} mm of the contour with {max_knots} knots"
            )
    return u


_SPLINE = types.Tuple((types.float64[:, ::1], types.float64[:, ::1]))


@njit(_SPLINE(_F8C, _F8V, _F8V), cache=True)
def _spline_at(ring, s, u):  # pragma: no cover - compiled
    """:func:`_closed_spline` of the ring with arc lengths ``s`` (at its points) at the
    ``u`` (four or more): numpy's steps (``np.interp``'s segment and arithmetic, the
    knots' slopes of :func:`_periodic_slopes`, ``np.linalg.norm``'s squares summed in
    order)."""
    n, m = u.size, s.size
    knots = np.empty((n, 2))
    j = 0
    for i in range(n):
        x = u[i]
        while j + 1 < m and s[j + 1] <= x:  # (the last point at or before x)
            j += 1
        for k in range(2):
            if j == m - 1 or s[j] == x or x < s[0]:  # (past either end: its point)
                knots[i, k] = ring[j, k]
            else:
                slope = (ring[j + 1, k] - ring[j, k]) / (s[j + 1] - s[j])
                knots[i, k] = slope * (x - s[j]) + ring[j, k]
    knots[n - 1, 0], knots[n - 1, 1] = knots[0, 0], knots[0, 1]
    d = _periodic_slopes(u, knots)
    tangents = np.empty((n - 1, 2))
    for i in range(n - 1):
        norm = np.sqrt(d[i, 0] * d[i, 0] + d[i, 1] * d[i, 1])
        tangents[i, 0], tangents[i, 1] = d[i, 0] / norm, d[i, 1] / norm
    return np.ascontiguousarray(knots[: n - 1]), tangents


@njit(types.Tuple((types.float64[::1], _SPLINE))(_F8C, types.int64), cache=True)
def _even_spline_of(ring, pieces):  # pragma: no cover - compiled
    """:func:`_even_spline`: ``np.linspace``'s steps (the length over ``pieces``, each
    index times it, the last the length itself)."""
    s = _arc_of(ring)
    total = s[s.size - 1]
    step = total / pieces
    u = np.empty(pieces + 1)
    for i in range(pieces + 1):
        u[i] = i * step + 0.0
    u[pieces] = total
    return u, _spline_at(ring, s, u)
