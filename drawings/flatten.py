"""A DXF entity's curve as a polyline within a chord tolerance of the true curve.

Lines and arcs (ARC, CIRCLE, a polyline's bulges) are flattened analytically: an arc of
radius r in n equal chords strays r (1 - cos(sweep / 2n)) from the arc, and n is the
fewest that keeps that within the tolerance. Ellipses and splines, whose curvature
varies, by halving each parameter interval until the curve at its quarter points lies
within the tolerance of the chord. Everything here is in the drawing's own units and its
world frame (WCS, x and y; a curve must lie in a plane z = const).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drawings.errors import DrawingError

__all__ = ["SUPPORTED", "FlatEdge", "arc_points", "entity_name", "flatten_entity"]

SUPPORTED = ("LINE", "ARC", "CIRCLE", "ELLIPSE", "LWPOLYLINE", "POLYLINE", "SPLINE")
"""The DXF entity types that make outlines (INSERTs are expanded into them)."""

_MIN_PIECES = 8  # a parametric curve's first split, before any halving
_MAX_DEPTH = 24  # halvings of one interval at most


@dataclass(frozen=True)
class FlatEdge:
    """One entity's curve, flattened.

    Attributes:
        points: Its vertices in order (K, 2), in the drawing's units (WCS x, y).
        closed: It closes on itself (a circle, a closed polyline): its last vertex is not
            repeated.
        kind: The DXF type (``LINE``, ``ARC``, ...).
        handle: The entity's handle (an INSERT's entities: the INSERT's, ``/`` the block's
            name).
        layer: Its layer.
    """

    points: np.ndarray
    closed: bool
    kind: str
    handle: str
    layer: str

    def name(self) -> str:
        return entity_name(self.kind, self.handle, self.layer)


def _pieces(radius: float, sweep: float, tol: float) -> int:
    """The fewest equal chords of an arc within ``tol`` of it."""
    if radius <= tol:
        return max(1, math.ceil(abs(sweep) / (math.pi / 2)))
    step = 2.0 * math.acos(1.0 - tol / radius)
    return max(1, math.ceil(abs(sweep) / step - 1e-9))


def arc_points(
    center: np.ndarray, radius: float, start: float, sweep: float, tol: float
) -> np.ndarray:
    """An arc from angle ``start`` through ``sweep`` [rad] (positive: counter-clockwise)
    as chords within ``tol``, both ends included (K, 2)."""
    n = _pieces(radius, sweep, tol)
    t = start + sweep * np.linspace(0.0, 1.0, n + 1)
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])


def _bulge_arc(p0: np.ndarray, p1: np.ndarray, bulge: float, tol: float) -> np.ndarray:
    """The arc a polyline's bulge makes from ``p0`` to ``p1`` (bulge = tan(sweep / 4)),
    without its last point."""
    chord = p1 - p0
    c = float(np.hypot(*chord))
    if abs(bulge) < 1e-12 or c == 0.0:
        return p0[None, :]
    sweep = 4.0 * math.atan(bulge)
    radius = c / (2.0 * abs(math.sin(sweep / 2.0)))
    # the centre: off the chord's midpoint, to the left for a counter-clockwise arc
    mid = 0.5 * (p0 + p1)
    normal = np.array([-chord[1], chord[0]]) / c
    h = radius * math.cos(sweep / 2.0) * math.copysign(1.0, bulge)
    center = mid + normal * h
    start = math.atan2(p0[1] - center[1], p0[0] - center[0])
    return arc_points(center, radius, start, sweep, tol)[:-1]


def _adaptive(f: Callable[[np.ndarray], np.ndarray], t0: float, t1: float, tol: float):
    """A parametric curve ``f(t) -> (len(t), 2)`` on [t0, t1] as chords within ``tol``."""
    ts = list(np.linspace(t0, t1, _MIN_PIECES + 1))
    out = [ts[0]]
    stack = [(ts[i], ts[i + 1], 0) for i in range(len(ts) - 1)][::-1]
    while stack:
        a, b, depth = stack.pop()
        probe = np.array([a, a + 0.25 * (b - a), a + 0.5 * (b - a), a + 0.75 * (b - a), b])
        p = f(probe)
        chord = p[4] - p[0]
        length = float(np.hypot(*chord))
        inner = p[1:4] - p[0]
        if length > 0.0:
            dev = np.abs(inner[:, 0] * chord[1] - inner[:, 1] * chord[0]) / length
        else:
            dev = np.hypot(inner[:, 0], inner[:, 1])
        if depth < _MAX_DEPTH and float(dev.max()) > tol:
            m = 0.5 * (a + b)
            stack.append((m, b, depth + 1))
            stack.append((a, m, depth + 1))
        else:
            out.append(b)
    return f(np.asarray(out))


def _ocs_to_wcs(entity, pts: np.ndarray, elevation: float) -> np.ndarray:
    """Points in an entity's object coordinate system to the WCS's x, y (the entity must
    lie in a plane parallel to the xy plane)."""
    extrusion = np.asarray(tuple(entity.dxf.get("extrusion", (0.0, 0.0, 1.0))), dtype=float)
    extrusion /= np.linalg.norm(extrusion)
    if abs(abs(extrusion[2]) - 1.0) > 1e-9:
        raise DrawingError(
            f"{_tag(entity)} does not lie in the xy plane (extrusion {extrusion.round(6).tolist()})"
        )
    if extrusion[2] > 0.0:
        return pts
    ocs = entity.ocs()
    return np.array([tuple(ocs.to_wcs((x, y, elevation)))[:2] for x, y in pts])


def entity_name(kind: str, handle: str, layer: str) -> str:
    """An entity as the messages name it: ``TYPE #handle (layer 'L')``."""
    return f"{kind} #{handle} (layer {layer!r})"


def _tag(entity) -> str:
    return entity_name(entity.dxftype(), entity.dxf.handle, entity.dxf.layer)


def _planar(entity, z: np.ndarray) -> None:
    if len(z) and float(np.ptp(z)) > 1e-9 * max(1.0, float(np.abs(z).max())):
        raise DrawingError(f"{_tag(entity)} is not flat: its z spans {float(np.ptp(z)):.6g}")


def _polyline(entity, tol: float, vertices: list[tuple[float, float, float]], closed: bool):
    pts = np.array([(x, y) for x, y, _ in vertices], dtype=float)
    bulges = [b for _, _, b in vertices]
    n = len(pts)
    if closed and n > 1 and np.allclose(pts[0], pts[-1]):
        pts, bulges, n = pts[:-1], bulges[:-1], n - 1
    out = []
    for i in range(n if closed else n - 1):
        out.append(_bulge_arc(pts[i], pts[(i + 1) % n], bulges[i], tol))
    if not closed:
        out.append(pts[-1:])
    return np.vstack(out) if out else pts


def flatten_entity(entity, tol: float, handle: str | None = None) -> FlatEdge | None:
    """One entity of :data:`SUPPORTED` as a :class:`FlatEdge` (``tol`` in the drawing's
    units; ``handle``: what to call it, else its own handle); None for a type that makes
    no outline."""
    kind = entity.dxftype()
    if kind not in SUPPORTED:
        return None
    name = handle if handle is not None else str(entity.dxf.handle)
    layer = str(entity.dxf.get("layer", "0"))
    closed = False
    if kind == "LINE":
        s, e = np.array(entity.dxf.start), np.array(entity.dxf.end)
        _planar(entity, np.array([s[2], e[2]]))
        pts = np.array([s[:2], e[:2]])
    elif kind in ("ARC", "CIRCLE"):
        c = np.array(entity.dxf.center, dtype=float)
        r = float(entity.dxf.radius)
        if kind == "CIRCLE":
            start, sweep, closed = 0.0, 2.0 * math.pi, True
        else:
            start = math.radians(entity.dxf.start_angle)
            sweep = (math.radians(entity.dxf.end_angle) - start) % (2.0 * math.pi)
            sweep = sweep if sweep > 1e-12 else 2.0 * math.pi
        pts = arc_points(c[:2], r, start, sweep, tol)
        if closed:
            pts = pts[:-1]
        pts = _ocs_to_wcs(entity, pts, float(c[2]))
    elif kind == "ELLIPSE":
        e = entity.construction_tool()
        _planar(entity, np.array([e.center.z, e.center.z + e.major_axis.z]))
        if abs(e.extrusion.normalize().z) < 1.0 - 1e-9:
            raise DrawingError(f"{_tag(entity)} does not lie in the xy plane")
        t0, t1 = e.start_param, e.end_param
        span = (t1 - t0) % (2.0 * math.pi) or 2.0 * math.pi
        closed = span > 2.0 * math.pi - 1e-9

        def f(t: np.ndarray) -> np.ndarray:
            return np.array([tuple(v)[:2] for v in e.vertices(t)])

        pts = _adaptive(f, t0, t0 + span, tol)
        if closed:
            pts = pts[:-1]
    elif kind == "LWPOLYLINE":
        elevation = float(entity.dxf.get("elevation", 0.0))
        verts = [(x, y, b) for x, y, b in entity.get_points("xyb")]
        pts = _ocs_to_wcs(entity, _polyline(entity, tol, verts, entity.closed), elevation)
        closed = bool(entity.closed)
    elif kind == "POLYLINE":
        if entity.is_3d_polyline:
            z = np.array([v.dxf.location[2] for v in entity.vertices])
            _planar(entity, z)
        if entity.is_poly_face_mesh or entity.is_polygon_mesh:
            raise DrawingError(f"{_tag(entity)} is a mesh, not an outline")
        verts = [
            (v.dxf.location[0], v.dxf.location[1], float(v.dxf.get("bulge", 0.0)))
            for v in entity.vertices
        ]
        elevation = float(entity.dxf.elevation[2]) if entity.is_2d_polyline else 0.0
        pts = _polyline(entity, tol, verts, entity.is_closed)
        if entity.is_2d_polyline:
            pts = _ocs_to_wcs(entity, pts, elevation)
        closed = bool(entity.is_closed)
    else:  # SPLINE
        spline = entity.construction_tool()
        cps = np.array([tuple(p) for p in spline.control_points])
        _planar(entity, cps[:, 2])

        def f(t: np.ndarray) -> np.ndarray:
            return np.array([tuple(v)[:2] for v in spline.points(np.clip(t, 0.0, spline.max_t))])

        pts = _adaptive(f, 0.0, spline.max_t, tol)
        closed = bool(entity.closed) or bool(np.allclose(pts[0], pts[-1], atol=tol * 1e-3))
        if closed and np.allclose(pts[0], pts[-1], atol=tol):
            pts = pts[:-1]
    pts = np.asarray(pts, dtype=float)
    if len(pts) >= 2:  # drop repeated vertices (a zero-length bulge segment, a knot)
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > tol * 1e-6
        pts = pts[keep]
    return FlatEdge(pts, closed, kind, name, layer)
