"""Each loop of a part's edge refined at its own level: the holes found inside a part (each
taken again at its own halfway level), and the outline's passes at the local level of
the two sides' greys."""

from __future__ import annotations

import cv2
import numpy as np

from vision.contour_types import ContourSettings
from vision.isoline import iso_loops, signed_area
from vision.levels import _two_levels

__all__ = []


def _holes(
    crop: np.ndarray, outer: np.ndarray, others: list[np.ndarray], level: float, s: ContourSettings
) -> list[tuple[np.ndarray, float, float]]:
    """The loops of ``others`` (iso-lines of ``crop`` at the whole part's ``level``) that
    are the part's holes: inside ``outer``, round grey below the level (belt seen through
    the part, not a light speck on it), of at least ``min_hole_px`` area; largest first.
    Each is then taken again at its own halfway level, between the belt in it and the
    part about it (a light estimated from the belt outside the part is off by a few
    percent in its middle, and a level off by 8 % of the contrast moves a blurred edge by
    a third of a pixel): (loop, its belt's level, the part's about it)."""
    ring = outer.astype(np.float32).reshape(-1, 1, 2)
    h, w = crop.shape
    m = s.edge_margin_px
    out = []
    for loop in others:
        if abs(signed_area(loop)) < s.min_hole_px:
            break  # (largest first: the rest are smaller)
        if cv2.pointPolygonTest(ring, (float(loop[0, 0]), float(loop[0, 1])), False) <= 0:
            continue
        x, y, bw, bh = cv2.boundingRect(loop.astype(np.float32))
        inside = np.zeros((bh + 1, bw + 1), np.uint8)
        pts = np.round((loop - (x, y)) * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillPoly(inside, [pts], 1, shift=4)
        under = crop[y : y + bh + 1, x : x + bw + 1]
        inside = inside[: under.shape[0], : under.shape[1]] > 0
        if not inside.any() or float(under[inside].mean()) >= level:
            continue
        x0, y0 = max(x - m, 0), max(y - m, 0)
        box = crop[y0 : min(y + bh + 1 + m, h), x0 : min(x + bw + 1 + m, w)]
        belt_h, part_h = _two_levels(box)
        own = iso_loops(box, 0.5 * (belt_h + part_h)) if part_h > belt_h else []
        area = abs(signed_area(loop))
        # (its own level's loop: the one of about its area nearest where it was)
        near = [
            q
            for q in own
            if 0.5 * area < abs(signed_area(q)) < 2.0 * area
            and np.hypot(*(q.mean(axis=0) + (x0, y0) - loop.mean(axis=0))) < 2.0
        ]
        if near:
            out.append((near[0] + (x0, y0), belt_h, part_h))
        else:
            out.append((loop, belt_h, part_h))
    return out


_LOCAL_PX = 2.5  # where the two sides' own greys are taken, either side of the edge [px]


_LOCAL_MOVE_PX = 1.0  # the most one pass moves an edge point [px]


_LOCAL_PASSES = 3  # (the first pass samples about the whole level's edge: off by up to a pixel)


def _local_passes(
    crop: np.ndarray, loop: np.ndarray, belt_level: float, part_level: float, hole: bool
) -> np.ndarray:
    """:func:`_at_local_level` ``_LOCAL_PASSES`` times, each from where the last put the
    edge, until a pass moves no point (the next would give the same)."""
    for _ in range(_LOCAL_PASSES):
        loop, moved = _at_local_level(crop, loop, belt_level, part_level, hole)
        if not moved:
            break
    return loop


def _at_local_level(
    crop: np.ndarray, loop: np.ndarray, belt_level: float, part_level: float, hole: bool = False
) -> tuple[np.ndarray, bool]:
    """The edge ``loop`` (in ``crop``'s pixels, the part above the belt) moved along its
    normal to where the grey crosses halfway between the two sides' own, each taken
    ``_LOCAL_PX`` off the edge: under a blur, one level for the whole part puts an edge
    off where the grey inside it is not the part's top (a side face seen beside it,
    darker: the L plate's seen 0.2 mm inside with a 0.8 px blur). Only where the two
    sides are the belt and a part (either side of the whole part's level) and their
    halfway is off that level by a tenth of the contrast: elsewhere the loop stays
    (a slot, a tab or a corner within reach). ``hole``: the loop is a hole's (the part
    outside it). Also whether any point moved."""
    n = len(loop)
    if n < 8:
        return loop, False
    tangent = np.roll(loop, -1, axis=0) - np.roll(loop, 1, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    if (signed_area(loop) < 0) != hole:  # (pointing into the part either way round)
        normal = -normal
    offs = np.arange(-_LOCAL_PX, _LOCAL_PX + 1e-9, 0.25, dtype=np.float32)
    # (the samples' coordinates in float32, each axis apart: a tenth of the time of
    # broadcasting the (n, k, 2) points in float64)
    lx, ly = loop[:, :1].astype(np.float32), loop[:, 1:].astype(np.float32)
    nx, ny = normal[:, :1].astype(np.float32), normal[:, 1:].astype(np.float32)
    prof = cv2.remap(
        np.asarray(crop, dtype=np.float32),
        lx + offs * nx,
        ly + offs * ny,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    level = 0.5 * (prof[:, :1] + prof[:, -1:])
    above = prof >= level
    # the first sample at or above the local level from the belt's side, where the
    # profile rises across it once (elsewhere, a corner or a gap: the loop as it was)
    first = np.argmax(above, axis=1)
    once = (np.diff(above.astype(np.int8), axis=1) != 0).sum(axis=1) == 1
    whole = 0.5 * (belt_level + part_level)
    contrast = part_level - belt_level
    ok = once & (first > 0) & (prof[:, 0] < whole) & (prof[:, -1] > whole)
    ok &= np.abs(level[:, 0] - whole) > 0.1 * contrast
    i = np.clip(first, 1, len(offs) - 1)
    rows = np.arange(n)
    v0, v1 = prof[rows, i - 1], prof[rows, i]
    frac = (level[:, 0] - v0) / np.where(v1 > v0, v1 - v0, 1.0)
    move = offs[i - 1] + 0.25 * np.clip(frac, 0.0, 1.0)
    move = np.where(ok & (np.abs(move) <= _LOCAL_MOVE_PX), move, 0.0)
    if not move.any():
        return loop, False
    return loop + move[:, None] * normal, True
