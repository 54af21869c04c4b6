"""Flattened edges chained into closed loops, and the loops told apart: the one outer
loop (the part's outline) and the holes inside it.

Edges join where their ends lie within the join tolerance of each other; every end must
meet exactly one other. A loop that crosses itself, two loops that cross, a second outer
loop, a loop inside a hole: each an error naming its entities, so nothing is half-read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from shapely.geometry import LinearRing, Polygon
from shapely.validation import explain_validity

from drawings.errors import DrawingError
from drawings.flatten import FlatEdge

__all__ = ["Loop", "chain_loops", "outline_and_holes"]


@dataclass(frozen=True)
class Loop:
    """A closed chain of edges.

    Attributes:
        points: Its vertices (N, 2), the last not repeating the first.
        edges: Which edge each vertex starts (N,), indices into the edges chained.
        names: The edges' names, as :meth:`FlatEdge.name` gives them.
    """

    points: np.ndarray
    edges: np.ndarray
    names: tuple[str, ...]

    @property
    def area(self) -> float:
        """Signed area (positive: counter-clockwise)."""
        x, y = self.points[:, 0], self.points[:, 1]
        return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))

    def entities(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.names[i] for i in self.edges))

    def reversed(self) -> Loop:
        # vertex i of the reversed loop starts the edge that vertex i+1 ended
        pts = self.points[::-1]
        edges = np.roll(self.edges[::-1], 1)
        return Loop(pts.copy(), edges.copy(), self.names)


def _fmt(p: np.ndarray, unit: str) -> str:
    return f"({p[0]:.4f}, {p[1]:.4f}) {unit}"


def chain_loops(edges: list[FlatEdge], join: float, unit: str = "") -> list[Loop]:
    """Chain ``edges`` into closed loops, their ends joined within ``join`` (the
    drawing's units; ``unit`` only names them in messages)."""
    names = tuple(e.name() for e in edges)
    loops: list[Loop] = []
    open_edges = []
    for k, e in enumerate(edges):
        if e.closed:
            if len(e.points) < 3:
                raise DrawingError(f"{e.name()} closes on fewer than three vertices", (e.name(),))
            loops.append(Loop(e.points, np.full(len(e.points), k), names))
        elif len(e.points) >= 2:
            open_edges.append(k)
    if not open_edges:
        return loops
    # the open edges' ends: 2j the start of open edge j, 2j + 1 its end
    ends = np.array([edges[k].points[i] for k in open_edges for i in (0, -1)], dtype=float).reshape(
        -1, 2
    )
    tree = cKDTree(ends)
    partner = np.full(len(ends), -1)
    for i in range(len(ends)):
        near = [j for j in tree.query_ball_point(ends[i], join) if j != i]
        if len(near) > 1:
            who = sorted({names[open_edges[j // 2]] for j in [i, *near]})
            raise DrawingError(
                f"{len(near) + 1} ends meet at {_fmt(ends[i], unit)}: the outline branches "
                f"there ({', '.join(who)}); an outline's every corner joins two edges",
                tuple(who),
            )
        if not near:
            d, j = tree.query(ends[i], k=2)
            gap, other = float(d[1]), int(j[1])
            me, them = names[open_edges[i // 2]], names[open_edges[other // 2]]
            raise DrawingError(
                f"the chain through {me} does not close: its end at {_fmt(ends[i], unit)} "
                f"is {gap:.6g} {unit} from the nearest end (of {them} at "
                f"{_fmt(ends[other], unit)}), more than the join tolerance {join:.6g} {unit}",
                (me, them),
            )
        partner[i] = near[0]
    used = np.zeros(len(open_edges), dtype=bool)
    for first in range(len(open_edges)):
        if used[first]:
            continue
        pts, who = [], []
        j, forward = first, True
        while not used[j]:
            used[j] = True
            k = open_edges[j]
            p = edges[k].points if forward else edges[k].points[::-1]
            pts.append(p[:-1])
            who.append(np.full(len(p) - 1, k))
            out_end = 2 * j + 1 if forward else 2 * j
            nxt = int(partner[out_end])
            j, forward = nxt // 2, nxt % 2 == 0
        loop_pts = np.vstack(pts)
        if len(loop_pts) < 3:
            raise DrawingError(
                f"the loop of {', '.join(sorted({names[k] for k in np.concatenate(who)}))} "
                "encloses no area",
            )
        loops.append(Loop(loop_pts, np.concatenate(who), names))
    return loops


def _crossing(loop: Loop) -> str:
    """Where a loop crosses itself, and the edges there."""
    why = explain_validity(Polygon(loop.points))
    at = None
    if "[" in why:
        try:
            xy = why[why.index("[") + 1 : why.index("]")].split()
            at = np.array([float(xy[0]), float(xy[1])])
        except (ValueError, IndexError):
            at = None
    if at is None:
        return why
    seg0, seg1 = loop.points, np.roll(loop.points, -1, axis=0)
    d = seg1 - seg0
    t = np.clip(np.sum((at - seg0) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-300), 0, 1)
    dist = np.hypot(*(seg0 + t[:, None] * d - at).T)
    near = np.argsort(dist)[:4]
    who = sorted({loop.names[loop.edges[i]] for i in near if dist[i] <= 1e-6 + dist.min() * 10})
    return f"at ({at[0]:.4f}, {at[1]:.4f}), where {', '.join(who)} cross"


def outline_and_holes(loops: list[Loop], unit: str = "") -> tuple[Loop, list[Loop]]:
    """The outer loop (counter-clockwise) and the holes inside it (clockwise)."""
    if not loops:
        raise DrawingError("the drawing has no closed outline (no LINE, ARC, ... on the layer)")
    for lp in loops:
        if not LinearRing(lp.points).is_simple:
            raise DrawingError(
                f"the loop of {', '.join(lp.entities())} crosses itself {_crossing(lp)}",
                lp.entities(),
            )
    polys = [Polygon(lp.points) for lp in loops]
    order = sorted(range(len(loops)), key=lambda i: -abs(loops[i].area))
    outer = [i for i in order if not any(polys[j].contains(polys[i]) for j in order if j != i)]
    if len(outer) > 1:
        said = "; ".join(
            f"{', '.join(loops[i].entities())} ({abs(loops[i].area):.6g} {unit}^2)" for i in outer
        )
        raise DrawingError(
            f"the drawing has {len(outer)} outer loops, one part has one: {said}; put one "
            "part's outline on a layer of its own (--layer) or in a drawing of its own",
            tuple(n for i in outer for n in loops[i].entities()),
        )
    o = outer[0]
    holes = [i for i in order if i != o]
    for i in holes:
        if not polys[o].contains(polys[i]):
            raise DrawingError(
                f"the loop of {', '.join(loops[i].entities())} crosses the outline",
                loops[i].entities(),
            )
        for j in holes:
            if j != i and polys[j].intersects(polys[i]):
                inside = polys[j].contains(polys[i]) or polys[i].contains(polys[j])
                what = "lies inside another hole" if inside else "crosses another hole"
                raise DrawingError(
                    f"the loop of {', '.join(loops[i].entities())} {what} "
                    f"({', '.join(loops[j].entities())})",
                    loops[i].entities() + loops[j].entities(),
                )
    out = loops[o] if loops[o].area > 0 else loops[o].reversed()
    hole_loops = [loops[i] if loops[i].area < 0 else loops[i].reversed() for i in holes]
    return out, hole_loops
