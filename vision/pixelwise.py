"""Pixel-by-pixel passes of the contour search, compiled: each is a few numpy array
operations in one loop, in the same float32 (or exact integer) arithmetic, so it gives
their pixels to the bit without their temporary arrays (each a fresh block of memory
and its page faults on every frame).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba import uint8 as u8

__all__ = []

_F4 = types.Array(types.float32, 2, "C", readonly=True)
_U1 = types.Array(u8, 2, "C", readonly=True)


@njit(types.Array(u8, 2, "C")(_F4), cache=True)
def _scaled8(flat):  # pragma: no cover - compiled
    """``np.clip(flat * 128.0, 0, 255).astype(np.uint8)`` of the float32 ``flat``."""
    h, w = flat.shape
    out = np.empty((h, w), np.uint8)
    k, top, zero = np.float32(128.0), np.float32(255.0), np.float32(0.0)
    for i in range(h):
        for j in range(w):
            out[i, j] = np.uint8(min(max(flat[i, j] * k, zero), top))
    return out


@njit(
    types.Tuple((types.Array(u8, 2, "C"), types.Array(u8, 2, "C"), types.int64))(
        _F4, types.int64, types.int64, *(types.float32,) * 5
    ),
    cache=True,
    error_model="numpy",  # (a division without the zero test: it vectorises)
)
def _edge_pixels(rows, x0, x1, level, low, high, belt, unit):  # pragma: no cover - compiled
    """For the box about a part's edge (columns ``x0`` to ``x1`` of the image's ``rows``),
    in one pass: the box ``< level`` (uint8 0/1); its grey in steps of ``unit`` from
    ``belt`` (64 at the belt: numpy's ``np.clip((box - belt) / unit + 64.0, 0,
    255).astype(np.uint8)``); and how many of its pixels lie strictly between ``low`` and
    ``high``. (The whole rows, C-ordered, and the box's columns, not the box as a view:
    a strided view's loop is not vectorised, six times slower.)"""
    h, w = rows.shape[0], x1 - x0
    below = np.empty((h, w), np.uint8)
    grey8 = np.empty((h, w), np.uint8)
    between = 0
    k64, top, zero = np.float32(64.0), np.float32(255.0), np.float32(0.0)
    for i in range(h):
        n = 0
        row = rows[i, x0:x1]  # (sliced: an index x0 + j would stop the vectorising)
        for j in range(w):  # (without a branch: the compiler vectorises it)
            v = row[j]
            below[i, j] = v < level
            grey8[i, j] = np.uint8(min(max((v - belt) / unit + k64, zero), top))
            n += (v > low) & (v < high)
        between += n
    return below, grey8, between


@njit(types.boolean(_U1), cache=True)
def _border_half_clear(mask):  # pragma: no cover - compiled
    """Whether at most half the border of ``mask`` is set: numpy's count of its first and
    last rows and columns (the corners counted twice), against their length."""
    h, w = mask.shape
    count = 0
    for j in range(w):
        count += (mask[0, j] != 0) + (mask[h - 1, j] != 0)
    for i in range(h):
        count += (mask[i, 0] != 0) + (mask[i, w - 1] != 0)
    return 2 * count <= 2 * (h + w)


_I8 = types.Array(types.int64, 2, "C", readonly=True)


@njit(types.boolean(_U1, _U1, _U1, _U1, u8, types.float64, _I8), cache=True)
def _any_far_above(high, low, below, ring, side, over, reach):  # pragma: no cover
    """Whether any pixel away from ``side`` has ``high - low`` above ``over`` (the uint8
    images' difference, exact: an integer above ``over`` is one at least its floor + 1;
    ``high`` at least ``low`` everywhere: a dilation and its image, an image and its
    erosion). Away: no pixel of ``below == side`` under the structuring element whose
    offsets (dy, dx) are ``reach`` (where ``cv2.dilate`` of the 0/1 image by it is 0, the
    border adding nothing; the element holding the pixel's 3 x 3), found without that
    dilation. ``ring``: ``below`` dilated over the 3 x 3 square for ``side`` 1, eroded
    for 0 (``ring != side``: no pixel on ``side`` in the 3 x 3). A pixel with ``high -
    low`` above ``over`` whose 3 x 3 has no pixel on ``side`` looks further, nearest
    first; the test of each row without a branch, vectorised (near an edge, the pixels
    so high have the other side beside them, and most rows have none to look for)."""
    h, w = high.shape
    if over >= 255.0:
        return False
    at_least = np.uint8(np.floor(over) + 1.0)
    flags = np.zeros(w, np.uint8)
    for i in range(h):
        hi, lo, near = high[i], low[i], ring[i]
        hit = 0
        for j in range(w):  # (without a branch: the compiler vectorises it)
            flags[j] = (near[j] != side) & (np.uint8(hi[j] - lo[j]) >= at_least)
            hit |= flags[j]
        if not hit:
            continue
        for j in range(w):
            if not flags[j]:
                continue
            found = False
            for k in range(reach.shape[0]):
                y, x = i + reach[k, 0], j + reach[k, 1]
                if 0 <= y < h and 0 <= x < w and below[y, x] == side:
                    found = True
                    break
            if not found:
                return True
    return False


@njit(
    types.Array(types.float32, 1, "C")(
        _F4, types.Array(types.boolean, 2, "A", readonly=True), types.int64, types.int64
    ),
    cache=True,
)
def _belt_steps(img, belt, step, most):  # pragma: no cover - compiled
    """The differences of neighbouring samples (every ``step``-th pixel of ``img``, each
    row's next minus this) where both are belt (``belt``, one per sample, row by row), as
    numpy's ``(sub[:, 1:] - sub[:, :-1])[belt[:, 1:] & belt[:, :-1]]`` orders them; more
    than ``most`` of them thinned to every (count // ``most``)-th, as ``d[::k]``."""
    n, m = belt.shape
    count = 0
    for i in range(n):
        for j in range(m - 1):
            count += belt[i, j] & belt[i, j + 1]
    every = count // most if count > most else 1
    out = np.empty((count + every - 1) // every, np.float32)
    k = 0
    for i in range(n):
        row = img[step * i]
        for j in range(m - 1):
            if belt[i, j] and belt[i, j + 1]:
                if k % every == 0:
                    out[k // every] = row[step * (j + 1)] - row[step * j]
                k += 1
    return out
