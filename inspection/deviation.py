"""The profile deviation of a seen closed contour from a drawing's closed outline, both
ways, placed along the outline (the outline's or a hole's: :mod:`inspection.profile`,
:mod:`inspection.holes`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from inspection.register import DrawingSamples

__all__ = ["PROFILE_STEP_M", "Deviation", "profile_deviation"]

PROFILE_STEP_M = 0.25e-3
"""The drawing's sampling for the profile [m]."""


@dataclass(frozen=True)
class Deviation:
    """The profile deviation along the drawing.

    Attributes:
        s_m: Where each value is along the drawing's outline, from its first vertex [m],
            ascending.
        dev_m: The signed deviation there [m] (positive: the part outside its drawing).
        length_m: The drawing's outline length [m].
        of_drawing: Which values are the drawing's samples (the rest: the seen points).
    """

    s_m: np.ndarray
    dev_m: np.ndarray
    length_m: float
    of_drawing: np.ndarray


def profile_deviation(seen_in_drawing: np.ndarray, drawing: DrawingSamples) -> Deviation:
    """The seen contour (N, 2) [m], already in the drawing's frame, against the drawing."""
    seen = np.asarray(seen_in_drawing, dtype=float)
    seen_poly = Polygon(seen)
    seen_line = DrawingSamples(seen, grid=False)  # (for its nearest points only)
    n = max(3, math.ceil(drawing.length / PROFILE_STEP_M))
    s_d = np.linspace(0.0, drawing.length, n, endpoint=False)
    seg = np.searchsorted(drawing.s0, s_d, side="right") - 1
    seg_len = np.hypot(*drawing.d[seg].T)
    pts = (
        drawing.a[seg]
        + ((s_d - drawing.s0[seg]) / np.maximum(seg_len, 1e-300))[:, None] * (drawing.d[seg])
    )
    # the drawing's points against the seen part: inside it, the part is over the profile
    near, _, _ = seen_line.nearest(pts)
    inside = shapely.contains_xy(seen_poly, pts[:, 0], pts[:, 1])
    dev_d = np.where(inside, 1.0, -1.0) * np.hypot(*(pts - near).T)
    # the seen points against the drawing: outside it, over the profile
    foot, _, s_s = drawing.nearest(seen)
    dist = np.hypot(*(seen - foot).T)
    draw_poly = Polygon(drawing.a)
    outside = ~shapely.contains_xy(draw_poly, seen[:, 0], seen[:, 1])
    dev_s = np.where(outside, dist, -dist)
    s = np.concatenate([s_d, s_s])
    dev = np.concatenate([dev_d, dev_s])
    mine = np.concatenate([np.ones(len(s_d), dtype=bool), np.zeros(len(s_s), dtype=bool)])
    order = np.argsort(s, kind="stable")
    return Deviation(s[order], dev[order], drawing.length, mine[order])
