"""The run log's numbers as CSV text, compiled (numba): many rows at once, each cell as
Python's ``"%.9g" % x`` writes it (an integer column's whole values as ``"%d"``), so
that a row a millisecond costs a few microseconds.

A cell is a float64. :data:`EMPTY` (a NaN of its own bit pattern) is an empty cell;
every other NaN is written ``nan``. The digits are exact: the nine significant digits
are the value scaled by an exact power of ten (one correctly rounded multiplication or
division) and rounded; where that product lies within a millionth of a rounding tie (a
few cells in a million), or the power of ten needed is not exact (beyond 1e22), the
kernel stops at that cell and :func:`format_rows` has Python's own formatting write it.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from numba import b1, njit, types
from numba import int64 as i8
from numba import uint8 as u1

__all__ = ["EMPTY", "MAX_CELL_BYTES", "format_rows"]

_EMPTY_BITS = 0x7FF8_0000_DEAD_BEEF
EMPTY: float = struct.unpack("<d", struct.pack("<Q", _EMPTY_BITS))[0]
"""An empty cell (a quiet NaN with its own payload: a NaN a computation gives is not it)."""

MAX_CELL_BYTES = 32
"""The most a cell's text and its separator take (-1.23456789e-308, or 20 digits)."""

_P10 = np.array([10.0**k for k in range(23)])  # exact in binary64 up to 1e22
_TIE = 1e-6  # how near a tie the scaled value may come before Python decides

_R = types.Array(types.float64, 1, "C", readonly=True)
_RB = types.Array(b1, 1, "C", readonly=True)


@njit(types.UniTuple(i8, 2)(_R, _RB, i8, u1[:]), cache=True)
def _format(cells, whole, start, out):  # pragma: no cover (compiled)
    """Cells ``start``.. of rows ``len(whole)`` wide into ``out``: (bytes written, the
    cell it stopped at). It stops at the end or before a cell it cannot write exactly
    (the separator before that cell written)."""
    ncols = whole.shape[0]
    n = cells.shape[0]
    p10 = _P10
    pos = 0
    digits = np.empty(20, np.uint8)
    bits = cells.view(np.int64)
    for c in range(start, n):
        col = c % ncols
        if col != 0:
            out[pos] = 44  # ,
            pos += 1
        x = cells[c]
        if bits[c] == _EMPTY_BITS:
            pass
        elif x != x:
            out[pos] = 110
            out[pos + 1] = 97
            out[pos + 2] = 110
            pos += 3
        elif math.isinf(x):
            if x < 0:
                out[pos] = 45
                pos += 1
            out[pos] = 105
            out[pos + 1] = 110
            out[pos + 2] = 102
            pos += 3
        elif whole[col] and x == math.floor(x) and abs(x) < 9.2e18:
            v = int(x)
            if v < 0 or (v == 0 and math.copysign(1.0, x) < 0):
                out[pos] = 45
                pos += 1
                v = -v
            k = 0
            while True:
                digits[k] = 48 + v % 10
                v //= 10
                k += 1
                if v == 0:
                    break
            for i in range(k):
                out[pos + i] = digits[k - 1 - i]
            pos += k
        elif x == 0.0:
            if math.copysign(1.0, x) < 0:
                out[pos] = 45
                pos += 1
            out[pos] = 48
            pos += 1
        else:
            ax = abs(x)
            # the decimal exponent from the binary one (one off at most: put right below)
            e = ((bits[c] >> 52) & 0x7FF) - 1023
            e = (e * 78913) >> 18  # floor(e log10 2)
            exact = True
            m = 0.0
            for _ in range(3):  # log10 may be one off near a power of ten
                k = 8 - e
                if k > 22 or k < -22:
                    exact = False
                    break
                m = ax * p10[k] if k >= 0 else ax / p10[-k]
                if m < 99999999.5:
                    e -= 1
                elif m >= 999999999.5:
                    e += 1
                else:
                    break
            frac = m - math.floor(m)
            if not exact or abs(frac - 0.5) < _TIE:
                return pos, c
            d = int(math.floor(m + 0.5))
            for i in range(9):
                digits[8 - i] = 48 + d % 10
                d //= 10
            last = 8  # the last digit kept: trailing zeros go
            while last > 0 and digits[last] == 48:
                last -= 1
            if x < 0:
                out[pos] = 45
                pos += 1
            if -4 <= e < 9:
                if e >= 0:
                    for i in range(e + 1):
                        out[pos] = digits[i]
                        pos += 1
                    if last > e:
                        out[pos] = 46
                        pos += 1
                        for i in range(e + 1, last + 1):
                            out[pos] = digits[i]
                            pos += 1
                else:
                    out[pos] = 48
                    out[pos + 1] = 46
                    pos += 2
                    for _ in range(-e - 1):
                        out[pos] = 48
                        pos += 1
                    for i in range(last + 1):
                        out[pos] = digits[i]
                        pos += 1
            else:
                out[pos] = digits[0]
                pos += 1
                if last > 0:
                    out[pos] = 46
                    pos += 1
                    for i in range(1, last + 1):
                        out[pos] = digits[i]
                        pos += 1
                out[pos] = 101  # e
                out[pos + 1] = 45 if e < 0 else 43
                pos += 2
                ae = abs(e)
                if ae >= 100:
                    out[pos] = 48 + ae // 100
                    pos += 1
                out[pos] = 48 + (ae // 10) % 10
                out[pos + 1] = 48 + ae % 10
                pos += 2
        if col == ncols - 1:
            out[pos] = 13
            out[pos + 1] = 10
            pos += 2
    return pos, n


def format_rows(cells: np.ndarray, whole: np.ndarray) -> bytes:
    """Rows of cells (float64, C order, a whole number of rows ``len(whole)`` wide) as
    CSV text, each row ending in CRLF; ``whole[j]``: column j's integral values are
    written as integers."""
    cells = np.ascontiguousarray(cells, dtype=np.float64).reshape(-1)
    whole = np.ascontiguousarray(whole, dtype=np.bool_)
    if cells.shape[0] % max(1, whole.shape[0]):
        raise ValueError(f"{cells.shape[0]} cells are not whole rows of {whole.shape[0]}")
    out = np.empty(MAX_CELL_BYTES * cells.shape[0] + 2, np.uint8)
    parts = []
    start = 0
    ncols = whole.shape[0]
    while start < cells.shape[0]:
        written, stop = _format(cells, whole, start, out)
        parts.append(out[:written].tobytes())
        if stop == cells.shape[0]:
            break
        text = f"{cells[stop]:.9g}"  # a tie, or beyond the exact powers of ten
        parts.append(text.encode() + (b"\r\n" if stop % ncols == ncols - 1 else b""))
        start = stop + 1
    return b"".join(parts)
