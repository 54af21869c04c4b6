"""The two levels about an edge: the belt's and the part's greys on either side, split at
their percentiles."""

from __future__ import annotations

import numpy as np

__all__ = []


def _two_levels(values: np.ndarray) -> tuple[float, float]:
    """The belt's level and the part's in ``values`` (a box about an edge, the part
    above): the medians either side of halfway between its 10th and 90th percentiles
    (robust to the share of each); a side with no value, its percentile."""
    lo_q, hi_q = np.percentile(values, (10.0, 90.0))
    inside = values >= 0.5 * (lo_q + hi_q)
    part = float(np.median(values[inside])) if inside.any() else float(hi_q)
    belt = float(np.median(values[~inside])) if (~inside).any() else float(lo_q)
    return belt, part
