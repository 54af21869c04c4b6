"""The two levels about an edge: the belt's and the part's greys on either side, split at
their percentiles."""

from __future__ import annotations

import numpy as np
from numba import njit, types

__all__ = ["sorted_median"]


def _two_levels(values: np.ndarray) -> tuple[float, float]:
    """The belt's level and the part's in ``values`` (a box about an edge, the part
    above): the medians either side of halfway between its 10th and 90th percentiles
    (robust to the share of each); a side with no value, its percentile.

    The values are sorted once and each statistic read from there: ``np.percentile``'s
    linear interpolation and ``np.median``'s middle (or the mean of the two middles),
    step for step, so the figures are those functions' to the last bit (a seventh of
    their time: they partition the values four times over)."""
    v = np.sort(values, axis=None)
    n = v.size
    lo_q, hi_q = _at(v, 0.1), _at(v, 0.9)
    # (the split compared in float64, as numpy compares a float32 array to a float64)
    k = int(np.count_nonzero(v < 0.5 * (lo_q + hi_q)))
    part = float(sorted_median(v[k:])) if k < n else float(hi_q)
    belt = float(sorted_median(v[:k])) if k > 0 else float(lo_q)
    return belt, part


def _at(v: np.ndarray, quantile: float) -> np.float64:
    """``np.percentile(v, 100 * quantile)`` of the sorted ``v``, its linear method's
    arithmetic as numpy does it (the weight in float64, the lower value's side first)."""
    n = v.size
    virtual = (n - 1) * quantile
    if virtual >= n - 1:
        return np.float64(v[-1])
    i = int(np.floor(virtual))
    t = np.float64(virtual - np.floor(virtual))
    a, b = v[i], v[i + 1]
    diff = b - a
    if t >= 0.5:
        return np.float64(b - diff * (1 - t))
    return np.float64(a + diff * t)


def sorted_median(v: np.ndarray) -> np.floating:
    """``np.median`` of the sorted, non-empty ``v`` (a numpy scalar of its type, as
    ``np.median`` gives it): its middle, or the mean of its two middles."""
    m = v.size
    if m % 2:
        return v[m // 2]
    # (np.mean's arithmetic for two: their sum in the array's type, halved, exactly)
    return (v[m // 2 - 1] + v[m // 2]) / 2


@njit(types.float32(types.Array(types.float32, 1, "C", readonly=True), types.float32), cache=True)
def _median_distance(v, centre):  # pragma: no cover - compiled
    """``sorted_median(np.sort(np.abs(v - centre)))`` of the sorted, non-empty float32 ``v``
    without the second sort: the distances below ``centre`` and above it are each sorted
    already (walking away from it), so the middle ones are found by merging the two
    walks (each distance numpy's float32 ``abs(v - centre)``, the two middles' mean its
    float32 sum halved)."""
    m = v.size
    right = 0
    while right < m and v[right] < centre:
        right += 1
    left = right - 1  # (v[left] < centre <= v[right])
    want = m // 2  # (the middle, and for an even count the one before it)
    prev = np.float32(0.0)
    here = np.float32(0.0)
    for _ in range(want + 1):
        prev = here
        if left >= 0 and (right >= m or abs(v[left] - centre) <= abs(v[right] - centre)):
            here = abs(v[left] - centre)
            left -= 1
        else:
            here = abs(v[right] - centre)
            right += 1
    if m % 2:
        return here
    return (prev + here) / np.float32(2.0)
