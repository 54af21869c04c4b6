"""A tool path along a part's contour: the tool's offset from the edge, a closed path of
parametric cubic splines through evenly spaced knots (the paper's experiment used 39
pieces), the tool's orientation along it, an approach from above and a return.

Frames: the contour comes in the cell frame (metres, z up) on the part's top face; the
path is in the same frame, ready for the program device (``control.path.Waypoints``).
The tool vector a is the tool axis, pointing down at the part and tilted by
``tilt_deg`` across the path (positive: its tip leans out of the part). b either runs
along the path's tangent (``b_mode = "tangent"``: the tool turns once about a over a
closed contour, which a wrist joint with a 360-degree range cannot follow without
reaching a limit) or keeps one direction in the cell frame (``"fixed"``, at
``b_azimuth_deg``, made perpendicular to a): for a tool symmetric about its axis (a
deburring spindle, a pen) the roll is free, and a fixed one needs no wrist turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from control.path import Waypoints
from vision.contours import VisionError

__all__ = ["ToolPathSettings", "tool_path"]


@dataclass(frozen=True)
class ToolPathSettings:
    """How the tool follows the contour.

    Attributes:
        offset_m: Tool centre from the edge, outward positive [m].
        pieces: Spline pieces of the closed contour.
        tilt_deg: Tilt of the tool axis from the vertical, across the path [deg].
        height_m: Tool centre above the part's top face [m].
        approach_m: Height of the approach and return point above the start [m].
        simplify_m: Tolerance of the contour's simplification before offsetting [m].
        b_mode: "tangent" (b along the path) or "fixed" (b at ``b_azimuth_deg``).
        b_azimuth_deg: Direction of a fixed b in the cell frame's x-y plane, from x [deg].
        start_near_m: The contour starts at its point nearest this (x, y) of the cell
            frame [m]; None: wherever the contour's first point happens to be.
    """

    offset_m: float = 0.0
    pieces: int = 39
    tilt_deg: float = 0.0
    height_m: float = 0.0
    approach_m: float = 0.05
    simplify_m: float = 1e-4
    b_mode: str = "tangent"
    b_azimuth_deg: float = 0.0
    start_near_m: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.b_mode not in B_MODES:
            raise ValueError(f"b_mode must be one of {B_MODES}, got {self.b_mode!r}")


B_MODES = ("tangent", "fixed")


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


def _closed_spline(ring: np.ndarray, pieces: int) -> tuple[np.ndarray, np.ndarray]:
    """Knots evenly spaced in arc length on a closed ring, and the unit tangents there of
    the periodic cubic spline through them."""
    seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    u = np.linspace(0.0, total, pieces + 1)
    knots = np.column_stack([np.interp(u, s, ring[:, k]) for k in range(2)])
    knots[-1] = knots[0]
    spline = CubicSpline(u, knots, bc_type="periodic")
    d = spline(u[:-1], 1)
    return knots[:-1], d / np.linalg.norm(d, axis=1, keepdims=True)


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
    pts = np.asarray(contour_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 3:
        raise VisionError(f"expected a contour of shape (N, 2) or (N, 3), got {pts.shape}")
    if st.pieces < 4:
        raise VisionError(f"expected at least 4 spline pieces, got {st.pieces}")
    # Simplified first (a pixel contour has a point per pixel), then repaired where it
    # touches itself.
    poly = Polygon(pts[:, :2]).simplify(st.simplify_m, preserve_topology=False).buffer(0)
    if poly.geom_type != "Polygon" or poly.area < 1e-8:
        raise VisionError("the contour encloses no area; no tool path")
    if st.offset_m:
        poly = poly.buffer(st.offset_m, join_style="round", quad_segs=8)
        if poly.is_empty or poly.geom_type != "Polygon":
            raise VisionError(f"an offset of {st.offset_m * 1000:.1f} mm leaves no single contour")
    ring = np.asarray(orient(poly, 1.0).exterior.coords)  # counter-clockwise from above
    if st.start_near_m is not None:
        ring = _start_at(ring, np.asarray(st.start_near_m, dtype=float))
    knots, tangents = _closed_spline(ring, st.pieces)
    z = z_m + st.height_m
    tilt = math.radians(st.tilt_deg)
    outward = np.column_stack([tangents[:, 1], -tangents[:, 0], np.zeros(len(tangents))])
    a = np.tile([0.0, 0.0, -math.cos(tilt)], (len(knots), 1)) + math.sin(tilt) * outward
    if st.b_mode == "tangent":
        b = np.column_stack([tangents, np.zeros(len(tangents))])
    else:
        az = math.radians(st.b_azimuth_deg)
        d = np.array([math.cos(az), math.sin(az), 0.0])
        b = d - (a @ d)[:, None] * a
        norm = np.linalg.norm(b, axis=1)
        if norm.min() < 1e-6:
            raise VisionError("a fixed b along the tool axis: choose another b_azimuth_deg")
        b /= norm[:, None]
    r = np.column_stack([knots, np.full(len(knots), z)])
    labels = tuple(f"c{i}" for i in range(len(knots)))
    above = r[0] + [0.0, 0.0, st.approach_m]
    # The approach comes down to the start and leaves along the contour's tangent: the
    # contour then starts level (with a vertical end, its spline, continuing it, would dip
    # into the part over its first piece: 1.7 mm with 39 pieces).
    approach = Waypoints(
        np.array([above, r[0]]),
        a[[0, 0]],
        b[[0, 0]],
        ("approach", "start"),
        end_tangent=np.array([tangents[0, 0], tangents[0, 1], 0.0]),
    )
    contour = Waypoints(
        np.vstack([r, r[:1]]), np.vstack([a, a[:1]]), np.vstack([b, b[:1]]), labels + ("end",)
    )
    ret = Waypoints(np.array([r[0], above]), a[[0, 0]], b[[0, 0]], ("", "return"))
    return [approach, contour, ret]
