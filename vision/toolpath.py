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

import functools
import math
from dataclasses import dataclass

import numpy as np
import shapely
from numba import njit, types

from control.path import Waypoints
from vision.contours import VisionError
from vision.isoline import signed_area
from vision.simplify import proven_simple, ring_kept
from vision.splines import (
    _closed_spline,
    _even_spline,
    _fitted_arcs,
    _smoothed_headings,
    _start_at,
    polyline_distances,
)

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
        if not 0 <= self.simplify_m < math.inf:
            raise ValueError(f"simplify_m must be 0 or more [m], got {self.simplify_m}")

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


@functools.lru_cache(maxsize=16)
def _labels(n: int) -> tuple[str, ...]:
    """The knots' labels, c0 to c(n-1)."""
    return tuple(f"c{i}" for i in range(n))


def _simplify_m(st: ToolPathSettings) -> float:
    """The contour's simplification: ``simplify_m``, or within a tolerance a fifth of it
    at most (the fit takes the rest, so the path stays within it of the contour itself)."""
    if st.pieces is not None:
        return st.simplify_m
    return min(st.simplify_m, 0.2 * st.path_tolerance_m)


_POLYGON = 3  # (shapely.get_type_id's)


def _ring(contour_m: np.ndarray, st: ToolPathSettings) -> np.ndarray:
    """The closed ring the tool follows (first point = last), counter-clockwise from
    above: the contour simplified, repaired where it touches itself, offset, and begun
    where asked."""
    pts = np.asarray(contour_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 3:
        raise VisionError(f"expected a contour of shape (N, 2) or (N, 3), got {pts.shape}")
    # Simplified first (a pixel contour has a point per pixel), then repaired where it
    # touches itself.
    # (shapely's functions, not its geometries' methods: the same GEOS calls, with a
    # third of the Python calls about them)
    tol = _simplify_m(st)
    poly = _simple(pts[:, :2], tol) if st.offset_m else None
    if poly is None:
        poly = shapely.buffer(_simplified(pts[:, :2], tol), 0.0)
        if shapely.get_type_id(poly) != _POLYGON or shapely.area(poly) < 1e-8:
            raise VisionError("the contour encloses no area; no tool path")
    if st.offset_m:
        poly = shapely.buffer(poly, st.offset_m, quad_segs=8, join_style="round")
        if shapely.get_type_id(poly) != _POLYGON:
            raise VisionError(f"an offset of {st.offset_m * 1000:.1f} mm leaves no single contour")
    ring = shapely.get_coordinates(shapely.get_exterior_ring(poly))
    if len(ring) < 4:  # (an empty polygon: all offset away)
        raise VisionError(f"an offset of {st.offset_m * 1000:.1f} mm leaves no single contour")
    # counter-clockwise from above (as shapely.orient_polygons turns it: the ring reversed)
    if signed_area(ring) < 0:
        ring = np.ascontiguousarray(ring[::-1])
    if st.start_near_m is not None:
        ring = _start_at(ring, np.asarray(st.start_near_m, dtype=float))
    return ring


def _simple(pts: np.ndarray, tol: float) -> shapely.Geometry | None:
    """The polygon of the points GEOS's simplification keeps of ``pts``
    (:func:`vision.simplify.ring_kept`), clockwise, where it is valid (proven simple
    without GEOS, :func:`vision.simplify.proven_simple`, or else by GEOS) and encloses an
    area; else None. Valid, it is what ``shapely.buffer(polygon, 0)`` of it would be for
    an offset (which turns it clockwise and starts it at another of its points; GEOS's
    offset of either is the same to the bit, tests/test_vision_toolpath.py)."""
    kept = ring_kept(pts, tol)
    if len(kept) < 4:
        return None
    area = signed_area(kept)
    if abs(area) < 1e-8:
        return None
    ring = kept[::-1] if area > 0 else kept
    poly = shapely.polygons(ring)
    return poly if proven_simple(ring) or shapely.is_valid(poly) else None


def _simplified(pts: np.ndarray, tol: float) -> shapely.Geometry:
    """``shapely.simplify(shapely.polygons(pts), tol, preserve_topology=False)``: the
    points GEOS would keep found without it (:func:`vision.simplify.ring_kept`, about
    half its time on a pixel contour), its polygon where that is valid (GEOS's own answer
    then), else GEOS's (which repairs it)."""
    kept = ring_kept(pts, tol)
    if len(kept) >= 4:
        poly = shapely.polygons(kept)
        if shapely.is_valid(poly):
            return poly
    return shapely.simplify(shapely.polygons(pts), tol, preserve_topology=False)


def _frames(
    knots: np.ndarray,
    heading: np.ndarray,
    z: float,
    sin_tilt: float,
    cos_tilt: float,
    lean: tuple[float, float] | None,
    along: tuple[float, float] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The knots' positions at height ``z``, tool axes a and b (see the module), each with
    the first knot's again at the end (the closed contour's rows), and b's shortest
    length before it was made a unit vector. ``lean``: a fixed tilt's direction
    (cos, sin), None: across the ``heading``; ``along``: a fixed b's, None: the
    heading's."""
    fixed_lean = lean is not None
    fixed_b = along is not None
    return _frames_of(
        knots, heading, z, sin_tilt, cos_tilt, fixed_lean, *(lean or (0.0, 0.0)), fixed_b,
        *(along or (0.0, 0.0)),
    )  # fmt: skip


_F8R = types.Array(types.float64, 2, "C", readonly=True)
_F8M = types.Array(types.float64, 2, "C")


@njit(
    types.Tuple((_F8M, _F8M, _F8M, types.float64))(
        _F8R, _F8R, *(types.float64,) * 3, types.boolean, *(types.float64,) * 2,
        types.boolean, *(types.float64,) * 2,
    ),
    cache=True,
)  # fmt: skip
def _frames_of(knots, heading, z, st, ct, fixed_lean, lc, ls, fixed_b, bc, bs):  # pragma: no cover
    """:func:`_frames`, knot by knot in one call (numpy's steps: a = (0, 0, -cos) + sin
    lean, b = d - (a . d) a, its norm's squares summed in order)."""
    n = knots.shape[0]
    r = np.empty((n + 1, 3))
    a = np.empty((n + 1, 3))
    b = np.empty((n + 1, 3))
    shortest = np.inf
    for i in range(n):
        h0, h1 = heading[i, 0], heading[i, 1]
        l0, l1 = (lc, ls) if fixed_lean else (h1, -h0)
        d0, d1 = (bc, bs) if fixed_b else (h0, h1)
        a0, a1, a2 = 0.0 + st * l0, 0.0 + st * l1, -ct + st * 0.0
        dot = a0 * d0 + a1 * d1 + a2 * 0.0
        b0, b1, b2 = d0 - dot * a0, d1 - dot * a1, 0.0 - dot * a2
        norm = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        shortest = min(shortest, norm)
        r[i, 0], r[i, 1], r[i, 2] = knots[i, 0], knots[i, 1], z
        a[i, 0], a[i, 1], a[i, 2] = a0, a1, a2
        b[i, 0], b[i, 1], b[i, 2] = b0 / norm, b1 / norm, b2 / norm
    for v in (r, a, b):  # (the contour closed: its first row again)
        if n > 0:
            v[n] = v[0]
    return r, a, b, shortest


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
        u, (knots, tangents) = _even_spline(ring, st.pieces)
    else:
        u = _fitted_arcs(ring, st.path_tolerance_m - _simplify_m(st))
        knots, tangents = _closed_spline(ring, u)
    z = z_m + st.height_m
    tilt = math.radians(st.tilt_deg)
    heading = tangents
    if st.turn_length_m > 0:
        heading = _smoothed_headings(ring, u[:-1], st.turn_length_m)
    tilt_az, b_az = math.radians(st.tilt_azimuth_deg), math.radians(st.b_azimuth_deg)
    r, a, b, shortest = _frames(
        np.ascontiguousarray(knots),
        np.ascontiguousarray(heading),
        z,
        math.sin(tilt),
        math.cos(tilt),
        None if st.tilt_mode == "across" else (math.cos(tilt_az), math.sin(tilt_az)),
        None if st.b_mode == "tangent" else (math.cos(b_az), math.sin(b_az)),
    )
    if shortest < 1e-6:
        raise VisionError("a fixed b along the tool axis: choose another b_azimuth_deg")
    labels = _labels(len(knots))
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
    contour = Waypoints(r, a, b, labels + ("end",))  # (closed: the first knot's rows again)
    ret = Waypoints(np.array([r[0], above]), a[[0, 0]], b[[0, 0]], ("", "return"))
    return [approach, contour, ret]
