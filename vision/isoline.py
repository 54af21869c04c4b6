"""Iso-lines of a grey image at a level, to sub-pixel precision (marching squares).

Each cell of four neighbouring pixel centres is cut by the level where its corners fall
on either side; the cut points lie on the cell's edges, at the linear interpolation of
the two end values (the bilinear image's iso-line there). Saddle cells (two opposite
corners above) are resolved by the cell's mean. The cut segments are then linked into
closed loops through the edges they share. An edge whose two pixels straddle the level
appears in exactly two cells, so inside the image every loop closes; loops that meet the
border of the region given are left out (a part cut by the view is found elsewhere).

Coordinates are pixels, x to the right and y down, (0, 0) the centre of the top-left
pixel. The loops are compiled (numba), one signature (a float32 image, its values taken
in float64: a compiled kernel of ours never compiles anew while running; another type is
rounded to float32 first), cached beside this file.
The kernel walks the cells in rows and keeps only the loops' points: nothing of the
image's size is made (a fresh image-sized work array costs its page faults, each call).
"""

from __future__ import annotations

import numpy as np
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types

__all__ = ["iso_loops", "path_length", "signed_area"]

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
_RM4 = types.Array(types.float32, 2, "C", readonly=True)
_OUT = types.Tuple((f8[:, :], i8[:], f8[:]))


@njit(types.void(_RM4, i8, i8, f8, types.Array(types.uint8, 1, "C")), cache=True)
def _row_up(F, i, x0, level, out):  # pragma: no cover - compiled
    """1 where row ``i`` of ``F`` from column ``x0`` on is at or above ``level``, else 0,
    into ``out`` (its size). (The row sliced first: an index x0 + j might be negative
    to the compiler, and its wrap-around test keeps the loop from being vectorised,
    ten times slower.)"""
    row = F[i, x0 : x0 + out.size]
    for j in range(out.size):
        out[j] = 1 if row[j] >= level else 0


@njit(i8(_RM4, i8, i8, f8), cache=True)
def _cut_cells(F, x0, w, level):  # pragma: no cover - compiled
    """How many cells of ``F``'s columns ``x0`` to ``x0 + w`` the level cuts (corners on
    both sides of it)."""
    h = F.shape[0]
    top = np.empty(w, dtype=np.uint8)
    bot = np.empty(w, dtype=np.uint8)
    n = 0
    _row_up(F, 0, x0, level, bot)
    for i in range(h - 1):
        top, bot = bot, top
        _row_up(F, i + 1, x0, level, bot)
        for j in range(w - 1):
            c = top[j] | (top[j + 1] << 1) | (bot[j + 1] << 2) | (bot[j] << 3)
            n += (c != 0) & (c != 15)
    return n


@njit(_OUT(_RM4, i8, i8, f8, _TABLE, i8), cache=True)
def _loops(G, x0, w, level, table, cap):  # pragma: no cover - compiled
    """The closed iso-loops at ``level`` of the window of ``G``'s columns ``x0`` to
    ``x0 + w`` (x from the window's first): all their points (P, 2) in (x, y), the
    index where each loop starts (with the total at the end), and each loop's shoelace
    area. The cells are visited in rows; an edge's point is shared through the row
    buffers of the cells above and to the left (a cut edge's two cells are both cut, the
    one above or to the left visited first), in one pass, and nothing of the image's size
    is made: room for ``cap`` cut edges (more: the starts are [-1], nothing else)."""
    h = G.shape[0]
    F = G[:, x0 : x0 + w]  # (read only at the cut cells; each row's scan is _row_up's)
    # (each row's pixels at or above the level once: a cell's four corners are its
    # neighbours'; bit 0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left)
    top = np.empty(w, dtype=np.uint8)
    bot = np.empty(w, dtype=np.uint8)
    ex = np.empty(cap)
    ey = np.empty(cap)
    # each cut edge joins at most two segments: their other ends' slots
    link = np.full((cap, 2), -1, dtype=np.int64)
    border = np.zeros(cap, dtype=np.bool_)
    n_slots = 0
    below = np.full(w, -1, dtype=np.int64)  # the bottom edge's slot of each cell ...
    below_row = np.full(w, -1, dtype=np.int64)  # ... of this row of cells
    seg = np.empty(4, dtype=np.int64)
    ks = np.empty(2, dtype=np.int64)
    # (which cells of a row are cut, in one vectorised pass, read eight at a time: most
    # of a row is uncut, and a cell-by-cell test with its branch takes four times as long)
    n_words = (w + 6) // 8
    cut = np.zeros(8 * n_words, dtype=np.uint8)
    cut_words = cut.view(np.uint64)
    _row_up(G, 0, x0, level, bot)
    for i in range(h - 1):
        top, bot = bot, top
        _row_up(G, i + 1, x0, level, bot)
        for j in range(w - 1):
            cut[j] = (top[j] ^ top[j + 1]) | (top[j] ^ bot[j]) | (bot[j] ^ bot[j + 1])
        right = -1  # the right edge's slot of the cell just visited (-1: none)
        right_j = -2
        for k in range(n_words):
            if cut_words[k] == 0:
                continue
            for j in range(8 * k, min(8 * k + 8, w - 1)):
                if cut[j] == 0:
                    continue
                case = np.int64(top[j] | (top[j + 1] << 1) | (bot[j + 1] << 2) | (bot[j] << 3))
                if n_slots + 4 > cap:  # (more cut edges than room: the caller asks again)
                    return np.empty((0, 2)), np.full(1, -1, dtype=np.int64), np.empty(0)
                for r in range(4):
                    seg[r] = table[case, r]
                if case == 5 or case == 10:
                    a, b = np.float64(F[i, j]), np.float64(F[i, j + 1])
                    c, d = np.float64(F[i + 1, j + 1]), np.float64(F[i + 1, j])
                    if (a + b + c + d) * 0.25 >= level:  # the above corners joined
                        if case == 5:
                            seg[0], seg[1], seg[2], seg[3] = 3, 2, 1, 0
                        else:
                            seg[0], seg[1], seg[2], seg[3] = 0, 3, 2, 1
                new_right = -1
                new_below = -1
                for k in range(0, 4, 2):
                    if seg[k] < 0:
                        break
                    for m in range(2):
                        side = seg[k + m]
                        t = -1
                        if side == 0 and below_row[j] == i - 1:
                            t = below[j]
                        elif side == 3 and right_j == j - 1:
                            t = right
                        elif side == 1:
                            t = new_right
                        elif side == 2:
                            t = new_below
                        if t < 0:  # first cut of this edge: its point
                            t = n_slots
                            n_slots += 1
                            if side == 0 or side == 2:
                                ii = i if side == 0 else i + 1
                                v0, v1 = np.float64(F[ii, j]), np.float64(F[ii, j + 1])
                                ex[t] = j + (level - v0) / (v1 - v0)
                                ey[t] = ii
                                border[t] = ii == 0 or ii == h - 1
                            else:
                                jj = j + 1 if side == 1 else j
                                v0, v1 = np.float64(F[i, jj]), np.float64(F[i + 1, jj])
                                ex[t] = jj
                                ey[t] = i + (level - v0) / (v1 - v0)
                                border[t] = jj == 0 or jj == w - 1
                            if side == 1:
                                new_right = t
                            elif side == 2:
                                new_below = t
                        ks[m] = t
                    for m in range(2):
                        t, other = ks[m], ks[1 - m]
                        if link[t, 0] < 0:
                            link[t, 0] = other
                        else:
                            link[t, 1] = other
                right, right_j = new_right, j
                if new_below >= 0:
                    below[j], below_row[j] = new_below, i
    used = np.zeros(n_slots, dtype=np.bool_)
    pts = np.empty((n_slots, 2))
    starts = np.empty(n_slots + 1, dtype=np.int64)
    areas = np.empty(n_slots)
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
            acc = 0.0
            for q in range(start, n_pts):
                r = q + 1 if q + 1 < n_pts else start
                acc += pts[q, 0] * pts[r, 1] - pts[r, 0] * pts[q, 1]
            areas[n_loops] = 0.5 * acc
            starts[n_loops] = start
            n_loops += 1
        else:
            n_pts = start
    starts[n_loops] = n_pts
    return pts[:n_pts].copy(), starts[: n_loops + 1].copy(), areas[:n_loops].copy()


def iso_loops(
    F: np.ndarray, level: float, box: tuple[int, int, int, int] | None = None
) -> list[np.ndarray]:
    """The closed iso-lines of the grey image ``F`` (2-D, any real type, taken as float32)
    at ``level``, or of its window ``box`` (rows y0 to y1, columns x0 to x1), each an
    (N, 2) array of (x, y) [px] from the window's corner, largest enclosed area first;
    those touching the window's border are left out. (A window, not a view of ``F``: the
    rows' scan vectorises over C-ordered rows only.)"""
    F = np.ascontiguousarray(F, dtype=np.float32)
    if F.ndim != 2:
        raise ValueError(f"expected a 2-D image of at least 2 x 2, got shape {F.shape}")
    y0, y1, x0, x1 = box if box is not None else (0, F.shape[0], 0, F.shape[1])
    rows, w = F[y0:y1], x1 - x0
    if min(rows.shape[0], w) < 2:
        raise ValueError(f"expected a 2-D image of at least 2 x 2, got shape {(y1 - y0, w)}")
    # (room for a loop round the view twice over; a view cut more, counted first: a cut
    # cell cuts 4 edges at most)
    pts, starts, areas = _loops(rows, x0, w, float(level), _SEGMENTS, 8 * (rows.shape[0] + w))
    if len(starts) and starts[0] < 0:
        cap = 4 * _cut_cells(rows, x0, w, float(level)) + 4
        pts, starts, areas = _loops(rows, x0, w, float(level), _SEGMENTS, cap)
    order = np.argsort(-np.abs(areas), kind="stable")
    return [pts[starts[k] : starts[k + 1]] for k in order]


def signed_area(p: np.ndarray) -> float:
    """The shoelace area of the closed polygon ``p`` (N, 2): positive counter-clockwise
    in (x, y)."""
    return float(_shoelace(np.asarray(p, dtype=np.float64)))


@njit(f8(_RM), cache=True)
def _shoelace(p):  # pragma: no cover - compiled
    """Half the sum of x[i] y[i+1] - x[i+1] y[i] round the closed polygon ``p``."""
    n = p.shape[0]
    acc = 0.0
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        acc += p[i, 0] * p[k, 1] - p[k, 0] * p[i, 1]
    return 0.5 * acc


def path_length(p: np.ndarray) -> float:
    """The length of the open polyline ``p`` (N, 2), first point to last."""
    return float(_length(np.asarray(p, dtype=np.float64)))


@njit(f8(_RM), cache=True)
def _length(p):  # pragma: no cover - compiled
    acc = 0.0
    for i in range(p.shape[0] - 1):
        acc += np.hypot(p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1])
    return acc


@njit(types.float64[:, ::1](_RM, f8, f8, f8), cache=True)
def begun_at_top(p, sign, ox, oy):  # pragma: no cover - compiled
    """The closed loop ``p`` (N, 2) moved by (``ox``, ``oy``), turned so that its
    shoelace area has the ``sign`` given, and begun at its topmost point (its y rounded
    to 6 decimals, as ``np.round``; of those the leftmost, of those the first), as
    OpenCV's contours begin: numpy's steps in one pass (the area of the moved loop, its
    rounding ``rint(y * 1e6) / 1e6``)."""
    n = p.shape[0]
    q = np.empty((n, 2))
    for i in range(n):
        q[i, 0] = p[i, 0] + ox
        q[i, 1] = p[i, 1] + oy
    out = np.empty((n, 2))
    if n == 0:
        return out
    if _shoelace(q) * sign < 0:
        q = q[::-1]
    first, top_y, top_x = 0, np.inf, np.inf
    for i in range(n):
        y = np.rint(q[i, 1] * 1e6) / 1e6
        if y < top_y or (y == top_y and q[i, 0] < top_x):
            first, top_y, top_x = i, y, q[i, 0]
    for i in range(n):
        k = i + first if i + first < n else i + first - n
        out[i, 0], out[i, 1] = q[k, 0], q[k, 1]
    return out
