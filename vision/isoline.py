"""Iso-lines of a grey image at a level, to sub-pixel precision (marching squares).

Each cell of four neighbouring pixel centres is cut by the level where its corners fall
on either side; the cut points lie on the cell's edges, at the linear interpolation of
the two end values (the bilinear image's iso-line there). Saddle cells (two opposite
corners above) are resolved by the cell's mean. The cut segments are then linked into
closed loops through the edges they share. An edge whose two pixels straddle the level
appears in exactly two cells, so inside the image every loop closes; loops that meet the
border of the region given are left out (a part cut by the view is found elsewhere).

Coordinates are pixels, x to the right and y down, (0, 0) the centre of the top-left
pixel. The loops are compiled (numba), one signature (float64: a compiled kernel of
ours never compiles anew while running), cached beside this file.
"""

from __future__ import annotations

import numpy as np
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types

__all__ = ["iso_loops", "signed_area"]

_RM = types.Array(f8, 2, "A", readonly=True)

# For each of the 16 cases (bit 0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left
# above the level), the cell edges its segments join: 0 top, 1 right, 2 bottom, 3 left;
# -1 for none. Cases 5 and 10 (saddles) are resolved in the code.
_SEGMENTS = np.array(
    [
        [-1, -1, -1, -1],
        [3, 0, -1, -1],
        [0, 1, -1, -1],
        [3, 1, -1, -1],
        [1, 2, -1, -1],
        [3, 0, 1, 2],  # saddle; as separated corners
        [0, 2, -1, -1],
        [3, 2, -1, -1],
        [2, 3, -1, -1],
        [2, 0, -1, -1],
        [0, 1, 2, 3],  # saddle
        [2, 1, -1, -1],
        [1, 3, -1, -1],
        [1, 0, -1, -1],
        [0, 3, -1, -1],
        [-1, -1, -1, -1],
    ],
    dtype=np.int64,
)


_TABLE = types.Array(i8, 2, "C", readonly=True)


@njit(types.Tuple((f8[:, :], i8[:]))(_RM, f8, _TABLE), cache=True)
def _loops(F, level, table):
    """The closed iso-loops of ``F`` at ``level``: all their points (P, 2) in (x, y), and
    the index where each loop starts (with the total at the end)."""
    h, w = F.shape
    n_h = h * (w - 1)  # horizontal edges (i, j)-(i, j+1): id i * (w - 1) + j
    n_edges = n_h + (h - 1) * w  # vertical edges (i, j)-(i+1, j): n_h + i * w + j
    # each pixel at or above the level once (a cell's four corners are its neighbours'),
    # then the cut cells, in rows (few: a loop's length), so the cut edges get compact
    # slots and the second pass visits only them
    up = np.empty((h, w), dtype=np.uint8)
    for i in range(h):
        for j in range(w):
            up[i, j] = 1 if F[i, j] >= level else 0
    cells = np.empty((h - 1) * (w - 1), dtype=np.int64)
    cases = np.empty((h - 1) * (w - 1), dtype=np.uint8)
    n_cut = 0
    for i in range(h - 1):
        for j in range(w - 1):
            c = up[i, j] | (up[i, j + 1] << 1) | (up[i + 1, j + 1] << 2) | (up[i + 1, j] << 3)
            if c != 0 and c != 15:
                cells[n_cut] = i * (w - 1) + j
                cases[n_cut] = c
                n_cut += 1
    cap = 4 * n_cut + 4  # a cell cuts at most 4 edges
    slot = np.full(n_edges, -1, dtype=np.int32)  # an edge's slot, once cut
    ex = np.empty(cap)
    ey = np.empty(cap)
    # each cut edge joins at most two segments: their other ends' slots
    link = np.full((cap, 2), -1, dtype=np.int64)
    border = np.zeros(cap, dtype=np.bool_)
    n_slots = 0
    seg = np.empty(4, dtype=np.int64)
    ids = np.empty(4, dtype=np.int64)
    ks = np.empty(2, dtype=np.int64)
    for q in range(n_cut):
        i, j = cells[q] // (w - 1), cells[q] % (w - 1)
        case = np.int64(cases[q])
        ids[0] = i * (w - 1) + j  # top
        ids[1] = n_h + i * w + j + 1  # right
        ids[2] = (i + 1) * (w - 1) + j  # bottom
        ids[3] = n_h + i * w + j  # left
        for r in range(4):
            seg[r] = table[case, r]
        if case == 5 or case == 10:
            a, b = F[i, j], F[i, j + 1]
            c, d = F[i + 1, j + 1], F[i + 1, j]
            if (a + b + c + d) * 0.25 >= level:  # the above corners joined
                if case == 5:
                    seg[0], seg[1], seg[2], seg[3] = 3, 2, 1, 0
                else:
                    seg[0], seg[1], seg[2], seg[3] = 0, 3, 2, 1
        for k in range(0, 4, 2):
            if seg[k] < 0:
                break
            for m in range(2):
                side = seg[k + m]
                e = ids[side]
                t = slot[e]
                if t < 0:  # first cut of this edge: its point
                    t = n_slots
                    slot[e] = t
                    n_slots += 1
                    if side == 0 or side == 2:
                        ii = i if side == 0 else i + 1
                        v0, v1 = F[ii, j], F[ii, j + 1]
                        ex[t] = j + (level - v0) / (v1 - v0)
                        ey[t] = ii
                        border[t] = ii == 0 or ii == h - 1
                    else:
                        jj = j + 1 if side == 1 else j
                        v0, v1 = F[i, jj], F[i + 1, jj]
                        ex[t] = jj
                        ey[t] = i + (level - v0) / (v1 - v0)
                        border[t] = jj == 0 or jj == w - 1
                ks[m] = t
            for m in range(2):
                t, other = ks[m], ks[1 - m]
                if link[t, 0] < 0:
                    link[t, 0] = other
                else:
                    link[t, 1] = other
    used = np.zeros(n_slots, dtype=np.bool_)
    pts = np.empty((n_slots, 2))
    starts = np.empty(n_slots + 1, dtype=np.int64)
    n_pts = 0
    n_loops = 0
    for e0 in range(n_slots):
        if used[e0] or link[e0, 0] < 0 or link[e0, 1] < 0:
            continue
        # walk from e0 until it closes (or runs into an open end: a loop at the border)
        start = n_pts
        prev, e = -1, e0
        closed = False
        on_border = False
        while True:
            used[e] = True
            pts[n_pts, 0], pts[n_pts, 1] = ex[e], ey[e]
            n_pts += 1
            on_border = on_border or border[e]
            nxt = link[e, 0] if link[e, 0] != prev else link[e, 1]
            if link[e, 0] == link[e, 1]:  # a two-edge loop
                nxt = link[e, 0]
            prev, e = e, nxt
            if e == e0:
                closed = True
                break
            if e < 0 or used[e]:
                break
        if closed and not on_border and n_pts - start >= 3:
            starts[n_loops] = start
            n_loops += 1
        else:
            n_pts = start
    starts[n_loops] = n_pts
    return pts[:n_pts].copy(), starts[: n_loops + 1].copy()


def iso_loops(F: np.ndarray, level: float) -> list[np.ndarray]:
    """The closed iso-lines of the grey image ``F`` (2-D, any real type) at ``level``,
    each an (N, 2) array of (x, y) [px], largest enclosed area first; those touching the
    image's border are left out."""
    F = np.asarray(F, dtype=np.float64)
    if F.ndim != 2 or min(F.shape) < 2:
        raise ValueError(f"expected a 2-D image of at least 2 x 2, got shape {F.shape}")
    pts, starts = _loops(F, float(level), _SEGMENTS)
    loops = [pts[starts[k] : starts[k + 1]] for k in range(len(starts) - 1)]
    return sorted(loops, key=lambda p: -abs(signed_area(p)))


def signed_area(p: np.ndarray) -> float:
    """The shoelace area of the closed polygon ``p`` (N, 2): positive counter-clockwise
    in (x, y)."""
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
