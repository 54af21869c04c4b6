"""A seen contour registered to its drawing: the rigid motion in the plane (x, y, yaw)
that lays the drawing's outline on the contour.

The start comes from the areas' moments (the centroids, the principal axes: two
rotations, a half turn apart) and a sweep of rotations every :data:`SWEEP_DEG` (a part
symmetric enough has principal axes that say nothing); each start is scored on a few
points, the best ones refined point-to-line (Gauss-Newton on the distances along the
drawing's normals, the nearest drawing point found in a k-d tree of the drawing sampled
every :data:`SAMPLE_M`) and the one with the least residual kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from control.errors import InputError

__all__ = [
    "EQUAL_FIT",
    "GRID_M",
    "SAMPLE_M",
    "SWEEP_DEG",
    "DrawingSamples",
    "Registration",
    "placed",
    "register",
]

SAMPLE_M = 0.2e-3
"""The drawing's sampling for the nearest-point search [m]."""

GRID_M = 0.2e-3
"""The nearest-sample lookup's cells [m] (finer for a small part)."""

SWEEP_DEG = 15.0
"""The rotation sweep's step [deg]."""

EQUAL_FIT = 0.1
"""Poses whose residuals are within this fraction of the best fit equally well."""

_SCORE_POINTS = 160  # seen points a start is scored on
_REFINED = 3  # best starts refined
_FIT_POINTS = 320  # seen points the starts are refined on
_POLISH = 2  # then steps on all of them
_ITERATIONS = 40
_CONVERGED_M = 1e-10  # an update this small ends the refinement


def placed(xy: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """Points of a part's frame (N, 2) placed at the pose (x, y, yaw) [m, rad]."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.asarray(xy, dtype=float) @ np.array([[c, s], [-s, c]]) + np.array([x_m, y_m])


def _moments(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """A closed polygon's area centroid, the angle of its principal axis [rad] and its
    anisotropy (0: the second moments say nothing of the axis)."""
    x, y = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    a = 0.5 * cross.sum()
    cx = ((x + x1) * cross).sum() / (6.0 * a)
    cy = ((y + y1) * cross).sum() / (6.0 * a)
    u, v = x - cx, y - cy
    u1, v1 = x1 - cx, y1 - cy
    c = u * v1 - u1 * v
    ixx = ((v * v + v * v1 + v1 * v1) * c).sum() / 12.0
    iyy = ((u * u + u * u1 + u1 * u1) * c).sum() / 12.0
    ixy = ((u * v1 + 2 * u * v + 2 * u1 * v1 + u1 * v) * c).sum() / 24.0
    angle = 0.5 * math.atan2(-2.0 * ixy, iyy - ixx)
    spread = math.hypot(iyy - ixx, 2.0 * ixy) / max(abs(ixx + iyy), 1e-300)
    return np.array([cx, cy]), angle, spread


class DrawingSamples:
    """A closed outline sampled densely, each sample with its segment, arc length and
    outward normal, in a k-d tree (made once per drawing, reused for every part).

    Args:
        outline: The outline (N, 2) [m], counter-clockwise.
        step_m: The sampling [m].
        grid: Nearest samples looked up in a grid made on first use (a drawing's, reused
            part after part); else in the k-d tree (an outline used once).
    """

    def __init__(self, outline: np.ndarray, step_m: float = SAMPLE_M, grid: bool = True) -> None:
        p = np.asarray(outline, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
            raise InputError("outline", f"expected (N >= 3, 2) points, got {p.shape}")
        self.a = p
        self.d = np.roll(p, -1, axis=0) - p
        seg_len = np.hypot(self.d[:, 0], self.d[:, 1])
        self.s0 = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
        self.length = float(seg_len.sum())
        counts = np.maximum(1, np.ceil(seg_len / step_m).astype(int))
        seg = np.repeat(np.arange(len(p)), counts)
        first = np.repeat(np.cumsum(counts) - counts, counts)
        frac = (np.arange(len(seg)) - first) / counts[seg]
        self.seg = seg
        self.points = p[seg] + frac[:, None] * self.d[seg]
        self.s = self.s0[seg] + frac * seg_len[seg]
        t = self.d / np.maximum(seg_len, 1e-300)[:, None]
        self.normal = np.column_stack([t[:, 1], -t[:, 0]])  # outward for counter-clockwise
        self.tree = cKDTree(self.points)
        self.centroid, self.axis_rad, self.spread = _moments(p)
        self._grid: tuple[np.ndarray, np.ndarray, float] | None = None
        self.uses_grid = grid

    def _lookup_grid(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The plane about the outline in cells of :data:`GRID_M` (or finer than a
        1000th of its size), each cell holding its nearest sample: made once (a
        Euclidean distance transform), then a point's nearest sample is one lookup."""
        if self._grid is None:
            lo, hi = self.points.min(axis=0), self.points.max(axis=0)
            size = float(np.max(hi - lo))
            h = min(GRID_M, size / 1000.0)
            margin = 0.25 * size
            origin = lo - margin
            shape = tuple(np.ceil((hi - lo + 2 * margin) / h).astype(int) + 1)
            cells = np.floor((self.points - origin) / h).astype(int)
            label = np.zeros(shape, dtype=np.int32)
            label[cells[:, 0], cells[:, 1]] = np.arange(1, len(cells) + 1)
            _, (ix, iy) = distance_transform_edt(label == 0, return_indices=True)
            self._grid = (label[ix, iy] - 1, origin, h)
        return self._grid

    def prepare(self) -> DrawingSamples:
        """Make the lookup grid now (a tenth of a second), not at the first part."""
        if self.uses_grid:
            self._lookup_grid()
        return self

    def nearest_sample(self, q: np.ndarray) -> np.ndarray:
        """The index of each point's nearest sample (M,) (to a grid cell's size; a point
        beyond the grid: the sample nearest its edge)."""
        grid, origin, h = self._lookup_grid()
        c = np.floor((q - origin) / h).astype(int)
        np.clip(c[:, 0], 0, grid.shape[0] - 1, out=c[:, 0])
        np.clip(c[:, 1], 0, grid.shape[1] - 1, out=c[:, 1])
        return grid[c[:, 0], c[:, 1]]

    def nearest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points (M, 2) to their nearest places on the outline: the foot points, the
        segments and the arc lengths there (exact on the segment found and its two
        neighbours)."""
        k = self.nearest_sample(q) if self.uses_grid else self.tree.query(q)[1]
        n = len(self.a)
        best_d = np.full(len(q), np.inf)
        foot = np.zeros_like(q)
        seg = np.zeros(len(q), dtype=int)
        s = np.zeros(len(q))
        for off in (-1, 0, 1):
            j = (self.seg[k] + off) % n
            a, d = self.a[j], self.d[j]
            dd = np.maximum(np.sum(d * d, axis=1), 1e-300)
            t = np.clip(np.sum((q - a) * d, axis=1) / dd, 0.0, 1.0)
            f = a + t[:, None] * d
            dist = np.hypot(*(q - f).T)
            better = dist < best_d
            best_d = np.where(better, dist, best_d)
            foot[better], seg[better] = f[better], j[better]
            s[better] = (self.s0[j] + t * np.sqrt(dd))[better]
        return foot, seg, s


@dataclass(frozen=True)
class Registration:
    """The pose of the drawing's frame in the seen contour's frame: seen = R(yaw) drawing
    + (x, y).

    Attributes:
        x_m, y_m, yaw_rad: The pose [m, rad].
        residual_m: The rms distance of the seen points from the placed drawing [m].
        starts: The starts tried. iterations: The refinement's steps on the one kept.
    """

    x_m: float
    y_m: float
    yaw_rad: float
    residual_m: float
    starts: int
    iterations: int

    def to_drawing(self, seen_xy: np.ndarray) -> np.ndarray:
        """Seen points (N, 2) in the drawing's frame."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        q = np.asarray(seen_xy, dtype=float) - np.array([self.x_m, self.y_m])
        return q @ np.array([[c, -s], [s, c]])

    def placed(self, drawing_xy: np.ndarray) -> np.ndarray:
        """Drawing points (N, 2) placed in the seen frame."""
        return placed(drawing_xy, self.x_m, self.y_m, self.yaw_rad)


def _refine(
    ds: DrawingSamples, seen: np.ndarray, yaw: float, t: np.ndarray, iterations: int = 0
) -> tuple[float, np.ndarray, float, int]:
    """Point-to-line Gauss-Newton from the pose (yaw, t) of seen -> drawing: the seen
    points q = R(yaw) p + t against the lines of the drawing's segments their nearest
    samples lie on (``iterations``: at most, else until converged); the rms of those
    distances at the pose found."""
    it, done = 0, False
    while True:
        c, s = math.cos(yaw), math.sin(yaw)
        q = seen @ np.array([[c, s], [-s, c]]) + t
        seg = ds.seg[ds.nearest_sample(q)]
        n = ds.normal[seg]
        r = np.einsum("ij,ij->i", q - ds.a[seg], n)
        if done or it >= (iterations or _ITERATIONS):
            break
        it += 1
        # d q / d yaw = R'(yaw) p = perp(q - t)
        dq = q - t
        J = np.column_stack([dq[:, 0] * n[:, 1] - dq[:, 1] * n[:, 0], n])
        step = np.linalg.solve(J.T @ J, -(J.T @ r))
        yaw += float(step[0])
        t = t + step[1:]
        done = float(np.abs(step[1:]).max()) < _CONVERGED_M and abs(step[0]) < 1e-9
    return yaw, t, float(np.sqrt(np.mean(r * r))), it


def register(
    seen_xy: np.ndarray, drawing: DrawingSamples, prior_yaw_rad: float = 0.0
) -> Registration:
    """The drawing's pose on the seen contour (closed polygon (N, 2) [m], the camera's
    outline of the part in the plane of its top). Of poses that fit equally well (a
    symmetric part's, within :data:`EQUAL_FIT` of the best residual), the one whose yaw
    is nearest ``prior_yaw_rad`` (where the part was meant to lie)."""
    seen = np.asarray(seen_xy, dtype=float)[:, :2]
    if len(seen) < 3 or not np.all(np.isfinite(seen)):
        raise InputError(
            "seen_xy", f"expected a contour of 3 or more finite points, got {seen.shape}"
        )
    c_seen, axis_seen, _ = _moments(seen)
    # starts: seen -> drawing rotations (the axes' and the sweep), each with the centroids
    rotations = [ds_axis - axis_seen for ds_axis in (drawing.axis_rad, drawing.axis_rad + math.pi)]
    rotations += list(np.radians(np.arange(0.0, 360.0, SWEEP_DEG)))
    pick = seen[np.linspace(0, len(seen) - 1, min(_SCORE_POINTS, len(seen))).astype(int)]
    # every start's points in one query
    yaws = np.asarray(rotations)
    c, s = np.cos(yaws), np.sin(yaws)
    R = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)  # (K, 2, 2): p @ R[k]
    t = drawing.centroid - np.einsum("j,kji->ki", c_seen, R)
    moved = np.einsum("nj,kji->kni", pick, R) + t[:, None, :]
    flat = moved.reshape(-1, 2)
    d2 = np.sum((flat - drawing.points[drawing.nearest_sample(flat)]) ** 2, axis=1)
    score = np.mean(d2.reshape(len(yaws), -1), axis=1)
    scored = [(float(score[k]), float(yaws[k]), t[k]) for k in np.argsort(score, kind="stable")]
    # the starts refined on a few hundred of the points, the poses kept polished on all
    few = seen[np.linspace(0, len(seen) - 1, min(_FIT_POINTS, len(seen))).astype(int)]
    refined = [_refine(drawing, few, yaw, t) for _, yaw, t in scored[:_REFINED]]
    least = min(r[2] for r in refined)
    refined = [
        _refine(drawing, seen, r[0], r[1], _POLISH)
        for r in refined
        if r[2] <= least * (1.0 + 2.0 * EQUAL_FIT) + 1e-9
    ]
    least = min(r[2] for r in refined)

    def off_prior(r) -> float:  # (seen -> drawing is -yaw: the drawing's pose is its inverse)
        return abs(math.remainder(-r[0] - prior_yaw_rad, 2.0 * math.pi))

    yaw, t, rms, it = min(
        (r for r in refined if r[2] <= least * (1.0 + EQUAL_FIT) + 1e-9), key=off_prior
    )
    # invert seen -> drawing (q = R p + t) into the drawing's pose in the seen frame
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, s], [-s, c]])  # row-vector form: q = p R + t
    pos = -t @ R.T
    yaw_d = math.remainder(-yaw, 2.0 * math.pi)
    return Registration(float(pos[0]), float(pos[1]), yaw_d, rms, len(rotations), it)
