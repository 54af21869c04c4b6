"""Each loop of a part's edge refined at its own level: the holes found inside a part (each
taken again at its own halfway level), and the outline's passes at the local level of
the two sides' greys."""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit, types

from vision.contour_types import ContourSettings
from vision.isoline import iso_loops, signed_area
from vision.levels import _two_levels
from vision.resample import _bilinear

__all__ = []


def _holes(
    flat: np.ndarray,
    at: tuple[int, int, int, int],
    outer: np.ndarray,
    others: list[np.ndarray],
    level: float,
    s: ContourSettings,
) -> list[tuple[np.ndarray, float, float]]:
    """The loops of ``others`` (iso-lines of the crop of ``flat`` ``at`` its rows y0 to y1
    and columns x0 to x1, in the crop's pixels, at the whole part's ``level``) that
    are the part's holes: inside ``outer``, round grey below the level (belt seen through
    the part, not a light speck on it), of at least ``min_hole_px`` area; largest first.
    Each is then taken again at its own halfway level, between the belt in it and the
    part about it (a light estimated from the belt outside the part is off by a few
    percent in its middle, and a level off by 8 % of the contrast moves a blurred edge by
    a third of a pixel): (loop, its belt's level, the part's about it)."""
    ring = outer.astype(np.float32).reshape(-1, 1, 2)
    cy, _, cx, _ = at
    crop = flat[at[0] : at[1], at[2] : at[3]]
    h, w = crop.shape
    m = s.edge_margin_px
    out = []
    for loop in others:
        area = abs(signed_area(loop))
        if area < s.min_hole_px:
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
        y1, x1 = min(y + bh + 1 + m, h), min(x + bw + 1 + m, w)
        belt_h, part_h = _two_levels(crop[y0:y1, x0:x1])
        own = []
        if part_h > belt_h:
            own = iso_loops(flat, 0.5 * (belt_h + part_h), (cy + y0, cy + y1, cx + x0, cx + x1))
        # (its own level's loop: the first, largest, of about its area near where it was)
        centre = loop.mean(axis=0)
        near = next(
            (
                q
                for q in own
                if 0.5 * area < abs(signed_area(q)) < 2.0 * area
                and np.hypot(*(q.mean(axis=0) + (x0, y0) - centre)) < 2.0
            ),
            None,
        )
        out.append((loop if near is None else near + (x0, y0), belt_h, part_h))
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
    if len(loop) < 8:
        return loop, False
    flip = (signed_area(loop) < 0) != hole  # (the normal turned to point into the part)
    whole = 0.5 * (belt_level + part_level)
    # (the levels in float32, as the samples are compared with them)
    out, moved = _local_kernel(
        np.asarray(crop, dtype=np.float32),
        np.ascontiguousarray(loop, dtype=np.float64),
        np.float32(whole),
        np.float32(0.1 * (part_level - belt_level)),
        flip,
    )
    return (out, True) if moved else (loop, False)


_OFFS = np.arange(-_LOCAL_PX, _LOCAL_PX + 1e-9, 0.25, dtype=np.float32)  # along the normal [px]


_F4A = types.Array(types.float32, 2, "A", readonly=True)
_F8C = types.Array(types.float64, 2, "C", readonly=True)


@njit(
    types.Tuple((types.float64[:, :], types.boolean))(
        _F4A, _F8C, types.float32, types.float32, types.boolean
    ),
    cache=True,
)
def _local_kernel(crop, loop, whole, tenth, flip):  # pragma: no cover - compiled
    """One pass of :func:`_at_local_level`: for each point, the profile along its normal
    (``_OFFS``), sampled as ``cv2.remap`` samples, and where it crosses its own two ends'
    halfway; the arithmetic numpy's would make (float32 for the samples, float64 for the
    normals), so the loop comes out as it did from those array operations."""
    n = loop.shape[0]
    k = _OFFS.size
    offs = _OFFS
    out = loop.copy()
    prof = np.empty(k, np.float32)
    moved = False
    half, quarter, one = np.float32(0.5), np.float32(0.25), np.float32(1.0)
    most = np.float32(_LOCAL_MOVE_PX)
    for p in range(n):
        a, b = loop[(p + 1) % n], loop[(p - 1) % n]
        tx, ty = a[0] - b[0], a[1] - b[1]
        norm = max(np.sqrt(tx * tx + ty * ty), 1e-9)
        tx, ty = tx / norm, ty / norm
        nx, ny = (ty, -tx) if flip else (-ty, tx)
        lx, ly = np.float32(loop[p, 0]), np.float32(loop[p, 1])
        nx4, ny4 = np.float32(nx), np.float32(ny)
        # the two ends first: where they are not either side of the whole part's level
        # with their halfway off it, the point stays whatever lies between
        end0 = _bilinear(crop, lx + offs[0] * nx4, ly + offs[0] * ny4)
        end1 = _bilinear(crop, lx + offs[k - 1] * nx4, ly + offs[k - 1] * ny4)
        level = half * (end0 + end1)
        if not (end0 < whole and end1 > whole and abs(level - whole) > tenth):
            continue
        for q in range(k):
            prof[q] = _bilinear(crop, lx + offs[q] * nx4, ly + offs[q] * ny4)
        # the first sample at or above the local level from the belt's side, where the
        # profile rises across it once (elsewhere, a corner or a gap: the point stays)
        first, changes = -1, 0
        for q in range(k):
            if prof[q] >= level and first < 0:
                first = q
            if q and (prof[q] >= level) != (prof[q - 1] >= level):
                changes += 1
        if not (changes == 1 and first > 0):
            continue
        v0, v1 = prof[first - 1], prof[first]
        frac = (level - v0) / (v1 - v0 if v1 > v0 else one)
        move = offs[first - 1] + quarter * min(max(frac, np.float32(0.0)), one)
        if abs(move) <= most and move != 0:
            out[p, 0] = loop[p, 0] + np.float64(move) * nx
            out[p, 1] = loop[p, 1] + np.float64(move) * ny
            moved = True
    return out, moved
