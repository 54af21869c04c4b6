"""A tool path along a part's contour: the tool's offset from the edge, a closed path of
parametric cubic splines through knots on it, the tool's orientation along it, an
approach from above and a return. The knots: ``pieces`` evenly spaced ones (the paper's
experiment used 39, the default), or (``pieces`` None) the fewest, greedily, such that
the spline the program device makes through them stays within ``path_tolerance_m`` of
the contour everywhere, placed where the spline strays (more at corners: a sharp one
gets knots a fraction of a millimetre apart, a turn the arm may not make at the tool's
speed).

Frames: the contour comes in the cell frame (metres, z up) on the part's top face; the
path is in the same frame, ready for the program device (``control.path.Waypoints``).
The tool vector a is the tool axis, pointing down at the part and tilted by
``tilt_deg``: across the path (``tilt_mode = "across"``, positive: its tip leans out of
the part; round a closed contour the axis sweeps a cone, and where the forearm lies
inside that cone q4 turns a whole turn per contour), or towards one direction of the
cell frame (``"fixed"``, at ``tilt_azimuth_deg``: the tool keeps one orientation, as a
dispensing nozzle or a marking laser may, and the wrist moves only as the arm's position
asks). b either runs
along the path's tangent (``b_mode = "tangent"``: the tool turns once about a over a
closed contour, which a wrist joint with a 360-degree range cannot follow without
reaching a limit) or keeps one direction in the cell frame (``"fixed"``, at
``b_azimuth_deg``, made perpendicular to a): for a tool symmetric about its axis (a
deburring spindle, a pen) the roll is free, and a fixed one needs no wrist turn.

The tilt's direction follows the contour's heading smoothed over ``turn_m`` of its
length: where the contour turns a sharp corner, the tool's position turns with it but
its axis turns over that length, which a wrist can follow at the tool's speed (a tilt
that turned with a corner a fraction of a millimetre round would swing the wrist in one
period). ``turn_m`` 0: the heading of the spline through the knots, at each knot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from control.path import Waypoints
from vision.contours import VisionError

__all__ = [
    "B_MODES",
    "TILT_MODES",
    "ToolPathSettings",
    "contour_path_error",
    "polyline_distances",
    "tool_path",
]


@dataclass(frozen=True)
class ToolPathSettings:
    """How the tool follows the contour.

    Attributes:
        offset_m: Tool centre from the edge, outward positive [m].
        pieces: Spline pieces of the closed contour, evenly spaced (the paper's fixed
            count, 39); None: as few as keep the path within ``path_tolerance_m``.
        path_tolerance_m: How far the program device's spline may stray from the
            (offset) contour, checked densely [m].
        tilt_deg: Tilt of the tool axis from the vertical [deg].
        tilt_mode: "across" (the tilt across the path, positive outward) or "fixed"
            (towards ``tilt_azimuth_deg``).
        tilt_azimuth_deg: Where a fixed tilt leans the tool's tip, in the cell frame's
            x-y plane, from x [deg].
        height_m: Tool centre above the part's top face [m].
        approach_m: Height of the approach and return point above the start [m].
        simplify_m: Tolerance of the contour's simplification before offsetting [m].
        b_mode: "tangent" (b along the path) or "fixed" (b at ``b_azimuth_deg``).
        b_azimuth_deg: Direction of a fixed b in the cell frame's x-y plane, from x [deg].
        start_near_m: The contour starts at its point nearest this (x, y) of the cell
            frame [m]; None: wherever the contour's first point happens to be.
        turn_m: Length of contour over which the tilt's direction turns through a
            corner [m] (a Gaussian of sigma ``turn_m / 4`` on the heading); 0: the
            spline's own heading at the knots; None: 0 with ``pieces``, else
            ``TURN_M``.
    """

    offset_m: float = 0.0
    pieces: int | None = 39
    tilt_deg: float = 0.0
    tilt_mode: str = "across"
    tilt_azimuth_deg: float = 0.0
    height_m: float = 0.0
    approach_m: float = 0.05
    simplify_m: float = 1e-4
    b_mode: str = "tangent"
    b_azimuth_deg: float = 0.0
    start_near_m: tuple[float, float] | None = None
    path_tolerance_m: float = 5e-5
    turn_m: float | None = None

    def __post_init__(self) -> None:
        if self.b_mode not in B_MODES:
            raise ValueError(f"b_mode must be one of {B_MODES}, got {self.b_mode!r}")
        if self.tilt_mode not in TILT_MODES:
            raise ValueError(f"tilt_mode must be one of {TILT_MODES}, got {self.tilt_mode!r}")
        if self.turn_m is not None and not self.turn_m >= 0:
            raise ValueError(f"turn_m must be 0 or more, got {self.turn_m}")

    @property
    def turn_length_m(self) -> float:
        """``turn_m`` with its default filled in [m]."""
        if self.turn_m is not None:
            return self.turn_m
        return 0.0 if self.pieces is not None else TURN_M


B_MODES = ("tangent", "fixed")
TILT_MODES = ("across", "fixed")
TURN_M = 0.02  # the tilt turns through a corner over 20 mm of contour, within a tolerance
LANDING_M = 1e-3  # within a tolerance, the approach turns level over its last mm [m]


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
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ring, axis=0), axis=1))])


def _closed_spline(ring: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots at the ring's arc lengths ``u`` (from 0 to its length: the last closes it),
    and the unit tangents there of the periodic cubic spline through them."""
    s = _arc(ring)
    knots = np.column_stack([np.interp(u, s, ring[:, k]) for k in range(2)])
    knots[-1] = knots[0]
    d = periodic_slopes(u, knots)  # (the spline in the ring's arc length)
    return knots[:-1], d / np.linalg.norm(d, axis=1, keepdims=True)


def periodic_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The first derivatives at ``x[:-1]`` of the periodic cubic spline (C2) through the
    points ``y`` (N + 1, D) at the increasing ``x`` (N + 1,), ``y[-1]`` equal to ``y[0]``:
    scipy's ``CubicSpline(x, y, bc_type="periodic")(x[:-1], 1)``, from the cyclic system
    of the knots' second derivatives M, h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i]
    M[i+1] = 6 (slope[i] - slope[i-1]), solved densely (a path's few dozen knots: a
    tenth of scipy's time, its checks and its general solver)."""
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


def _simplify_m(st: ToolPathSettings) -> float:
    """The contour's simplification: ``simplify_m``, or within a tolerance a fifth of it
    at most (the fit takes the rest, so the path stays within it of the contour itself)."""
    if st.pieces is not None:
        return st.simplify_m
    return min(st.simplify_m, 0.2 * st.path_tolerance_m)


def _ring(contour_m: np.ndarray, st: ToolPathSettings) -> np.ndarray:
    """The closed ring the tool follows (first point = last), counter-clockwise from
    above: the contour simplified, repaired where it touches itself, offset, and begun
    where asked."""
    pts = np.asarray(contour_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 3:
        raise VisionError(f"expected a contour of shape (N, 2) or (N, 3), got {pts.shape}")
    # Simplified first (a pixel contour has a point per pixel), then repaired where it
    # touches itself.
    poly = Polygon(pts[:, :2]).simplify(_simplify_m(st), preserve_topology=False).buffer(0)
    if poly.geom_type != "Polygon" or poly.area < 1e-8:
        raise VisionError("the contour encloses no area; no tool path")
    if st.offset_m:
        poly = poly.buffer(st.offset_m, join_style="round", quad_segs=8)
        if poly.is_empty or poly.geom_type != "Polygon":
            raise VisionError(f"an offset of {st.offset_m * 1000:.1f} mm leaves no single contour")
    ring = np.asarray(orient(poly, 1.0).exterior.coords)  # counter-clockwise from above
    if st.start_near_m is not None:
        ring = _start_at(ring, np.asarray(st.start_near_m, dtype=float))
    return ring


def contour_path_error(
    contour_m: np.ndarray, segments: list[Waypoints], settings: ToolPathSettings | None = None
) -> float:
    """How far the contour of :func:`tool_path`'s ``segments`` strays from the ring it was
    made for [m]: the program device's own path (control.path, the approach then the
    contour, sampled every 0.2 mm), across the ring and in height, both ways."""
    from control.path import SplinePath

    st = settings or ToolPathSettings()
    ring = _ring(contour_m, st)
    path = SplinePath()
    path.append(segments[0])
    n0 = len(path.r_list)
    path.append(segments[1])
    r = np.asarray(path.r_list[n0 - 1 :])
    z = float(segments[1].r[0][2])
    across = polyline_distances(r[:, :2], ring)
    back = polyline_distances(ring[:-1], r[:, :2])
    return float(max(np.hypot(across, r[:, 2] - z).max(), back.max()))


def tool_path(
    contour_m: np.ndarray, z_m: float, settings: ToolPathSettings | None = None
) -> list[Waypoints]:
    """The approach, the contour and the return, as three segments for the program device.

    Args:
        contour_m: The part's outer contour on its top face, (N, 2) or (N, 3), cell
            frame [m].
        z_m: Height of the part's top face [m].
        settings: Offset, pieces, tilt, heights.

    Raises:
        VisionError: a contour too small or degenerate for a path, or an offset that
            leaves nothing.
    """
    st = settings or ToolPathSettings()
    if st.pieces is not None and st.pieces < 4:
        raise VisionError(f"expected at least 4 spline pieces, got {st.pieces}")
    if st.pieces is None and not st.path_tolerance_m > 0:
        raise VisionError(f"expected a positive path tolerance, got {st.path_tolerance_m}")
    ring = _ring(contour_m, st)
    if st.pieces is not None:
        u = np.linspace(0.0, _arc(ring)[-1], st.pieces + 1)
    else:
        u = _fitted_arcs(ring, st.path_tolerance_m - _simplify_m(st))
    knots, tangents = _closed_spline(ring, u)
    z = z_m + st.height_m
    tilt = math.radians(st.tilt_deg)
    heading = tangents
    if st.turn_length_m > 0:
        heading = _smoothed_headings(ring, u[:-1], st.turn_length_m)
    if st.tilt_mode == "across":
        lean = np.column_stack([heading[:, 1], -heading[:, 0], np.zeros(len(heading))])
    else:
        az = math.radians(st.tilt_azimuth_deg)
        lean = np.tile([math.cos(az), math.sin(az), 0.0], (len(knots), 1))
    a = np.tile([0.0, 0.0, -math.cos(tilt)], (len(knots), 1)) + math.sin(tilt) * lean
    if st.b_mode == "tangent":  # the turn's, with a (made perpendicular to a fixed tilt)
        d = np.column_stack([heading, np.zeros(len(heading))])
    else:
        az = math.radians(st.b_azimuth_deg)
        d = np.tile([math.cos(az), math.sin(az), 0.0], (len(knots), 1))
    b = d - np.einsum("ij,ij->i", a, d)[:, None] * a
    norm = np.linalg.norm(b, axis=1)
    if norm.min() < 1e-6:
        raise VisionError("a fixed b along the tool axis: choose another b_azimuth_deg")
    b /= norm[:, None]
    r = np.column_stack([knots, np.full(len(knots), z)])
    labels = tuple(f"c{i}" for i in range(len(knots)))
    above = r[0] + [0.0, 0.0, st.approach_m]
    if st.pieces is not None:
        # The paper's: straight down onto the start; the contour's spline, continuing that
        # tangent (the program device's C1), turns level over its first piece by dipping
        # below the path's height (1.66 mm into the default job's part with 39 pieces).
        approach = Waypoints(np.array([above, r[0]]), a[[0, 0]], b[[0, 0]], ("approach", "start"))
    else:
        # Within a tolerance: down to 1 mm above the start, turning onto the contour's
        # tangent over that millimetre (never below it), so the contour starts level.
        landing = r[0] + [0.0, 0.0, min(LANDING_M, 0.5 * st.approach_m)]
        approach = Waypoints(
            np.array([above, landing, r[0]]),
            a[[0, 0, 0]],
            b[[0, 0, 0]],
            ("approach", "landing", "start"),
            end_tangent=np.array([tangents[0, 0], tangents[0, 1], 0.0]),
        )
    contour = Waypoints(
        np.vstack([r, r[:1]]), np.vstack([a, a[:1]]), np.vstack([b, b[:1]]), labels + ("end",)
    )
    ret = Waypoints(np.array([r[0], above]), a[[0, 0]], b[[0, 0]], ("", "return"))
    return [approach, contour, ret]
