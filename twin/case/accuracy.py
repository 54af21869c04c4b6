"""How far the tool was from a part's real edge: the end-to-end figure of a contour, and
its budget.

D (``D_mm``) is the tool against the reference path; the reference comes from the vision
and the spline. A part's figure here, ``D_part``, is the tool against the part's true
outline (where the scene puts it; in a hardware run, where the camera saw it): the tool
point's distance from the outline, less the tool's offset from the edge, and its height
above the part's top, less the path's height:

    D_part = hypot(sd(tool_xy) - offset, z_tool - (z_top + height))

with sd the signed distance to the outline in the plane of the part's top (positive
outside). Its budget: the vision (the contour found against the true outline, both
ways), the path (the reference against the contour found, by the same formula) and the
tracking (D on the contour).

Per period (in the run's loop, a real-time one in lockstep) only D_part itself is
computed, against the true outline (a few tens of vertices); the rest (the vision's
figure, the path's, the robot's against the contour seen, a camera contour of a
thousand points) when the figures are asked for, after the run.
"""

from __future__ import annotations

import math

import numpy as np

from control.cycle import AxisScheme
from vision.toolpath import polyline_distances

__all__ = ["ContourAccuracy", "OutlineDistance", "percentile"]


class OutlineDistance:
    """Signed distance in the plane to a closed polygon, positive outside.

    Args:
        outline: Its vertices (N, 2) [m], closed implicitly.
    """

    def __init__(self, outline: np.ndarray) -> None:
        p = np.asarray(outline, dtype=float)[:, :2]
        if len(p) >= 2 and np.allclose(p[0], p[-1]):
            p = p[:-1]
        if len(p) < 3:
            raise ValueError("an outline needs three vertices or more")
        self.a = p
        self.d = np.roll(p, -1, axis=0) - p
        self._closed = np.vstack([p, p[:1]])

    def signed(self, xy: np.ndarray) -> np.ndarray:
        """Signed distances of points (M, 2) [m]: positive outside, negative inside."""
        pts = np.atleast_2d(np.asarray(xy, dtype=float))[:, :2]
        dist = polyline_distances(pts, self._closed)
        # inside: an odd number of edges crossed by a ray towards +x
        y0, y1 = self.a[:, 1], self.a[:, 1] + self.d[:, 1]
        py = pts[:, 1:2]
        crosses = (y0[None, :] > py) != (y1[None, :] > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = self.a[None, :, 0] + (py - y0[None, :]) * self.d[None, :, 0] / self.d[None, :, 1]
        inside = (np.count_nonzero(crosses & (pts[:, 0:1] < x_at), axis=1) % 2) == 1
        return np.where(inside, -dist, dist)

    def resampled(self, step_m: float) -> np.ndarray:
        """Points along the outline every ``step_m`` or closer (its vertices included)."""
        out = []
        for a, d in zip(self.a, self.d, strict=True):
            n = max(1, math.ceil(math.hypot(*d) / step_m))
            out.extend(a + d * (k / n) for k in range(n))
        return np.asarray(out)


def percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


class ContourAccuracy:
    """One contour's end-to-end figures, gathered period by period.

    Args:
        axis: The scene's axis (the path frame to the cell frame).
        q7_frame_m: The q7 at which the outlines are given (a part on a conveyor: the
            belt where it arrived; on a rail's table: 0).
        true_outline: The part's real outline in the cell frame at ``q7_frame_m`` (N, 2)
            [m], or None (not known: a real camera's part).
        found_outline: The contour the vision found, in the same frame (N, 2) [m].
        z_top_m: The part's top [m].
        offset_m, height_m: The tool path's offset from the edge and height above the top.
        drawing_outline: The part's drawing placed where the camera saw it (the
            registered pose), in the same frame (N, 2) [m], or None (no drawing): the
            figure a real cell has, ``D_drawing``, by D_part's formula against it, from
            the twin's tool and from the robot's own feedback.
    """

    def __init__(
        self,
        axis: AxisScheme,
        q7_frame_m: float,
        true_outline: np.ndarray | None,
        found_outline: np.ndarray,
        z_top_m: float,
        offset_m: float,
        height_m: float,
        drawing_outline: np.ndarray | None = None,
    ) -> None:
        self.axis = axis
        self.q7_frame_m = q7_frame_m
        self.z_path = z_top_m + height_m
        self.offset_m = offset_m
        self.found = OutlineDistance(found_outline)
        self.true = OutlineDistance(true_outline) if true_outline is not None else None
        self.drawing = OutlineDistance(drawing_outline) if drawing_outline is not None else None
        self._tools: list[list[float]] = []  # the twin's tool on the contour (with a drawing)
        self.D_part_mm: list[float] = []  # the twin's tool against the true outline
        self._refs: list[list[float]] = []  # the reference on the contour (path frame)
        self._robot: list[list[float]] = []  # the robot's own tool there (path frame)

    def _errors_mm(self, outline: OutlineDistance, r_path) -> np.ndarray:
        """D_part's formula for points in the path frame (M, 3) [mm], in chunks."""
        pts = self.axis.to_base(np.asarray(r_path, dtype=float).reshape(-1, 3), self.q7_frame_m)
        out = []
        for k in range(0, len(pts), 256):
            p = pts[k : k + 256]
            lateral = outline.signed(p[:, :2]) - self.offset_m
            out.append(1000.0 * np.hypot(lateral, p[:, 2] - self.z_path))
        return np.concatenate(out) if out else np.zeros(0)

    def add(self, tool_path: list[float] | None, ref_path: list[float]) -> float | None:
        """One period on the contour: the tool (path frame; None in a kinematic run) and
        the reference. Returns the period's D_part [mm] (None without a true outline or a
        tool)."""
        self._refs.append(ref_path)
        if tool_path is not None and self.drawing is not None:
            self._tools.append(tool_path)
        if self.true is None or tool_path is None:
            return None
        d = float(self._errors_mm(self.true, tool_path)[0])
        self.D_part_mm.append(d)
        return d

    def add_robot(self, robot_tool_path: list[float]) -> None:
        """The real robot's tool, from its own feedback (path frame), to be judged against
        the contour seen."""
        self._robot.append(robot_tool_path)

    @property
    def D_seen_mm(self) -> list[float]:
        """The robot's own tool against the contour seen, each period [mm]."""
        return self._errors_mm(self.found, self._robot).tolist() if self._robot else []

    @property
    def D_drawing_mm(self) -> list[float]:
        """The twin's tool against the drawing placed where the camera saw the part [mm]."""
        if self.drawing is None or not self._tools:
            return []
        return self._errors_mm(self.drawing, self._tools).tolist()

    @property
    def D_drawing_robot_mm(self) -> list[float]:
        """The robot's own tool (its feedback) against the placed drawing [mm]: what a
        real cell measures of its tool against the part's drawing."""
        if self.drawing is None or not self._robot:
            return []
        return self._errors_mm(self.drawing, self._robot).tolist()

    @property
    def path_mm(self) -> list[float]:
        """The reference against the contour found, each period [mm]."""
        return self._errors_mm(self.found, self._refs).tolist() if self._refs else []

    @property
    def vision_mm(self) -> list[float]:
        """The contour found against the true outline, both ways, every 0.5 mm [mm]."""
        if self.true is None:
            return []
        there = np.abs(self.true.signed(self.found.resampled(0.5e-3)))
        back = np.abs(self.found.signed(self.true.resampled(0.5e-3)))
        return (1000.0 * np.concatenate([there, back])).tolist()

    def drawing_figures(self) -> dict[str, float | None]:
        """The parts log's figures only: D_drawing (the twin's tool and the robot's) and
        D_part, max and rms [mm]. Against the drawing's few hundred vertices, not the
        camera's contour of thousands: cheap enough for a thread beside a real-time loop
        (:meth:`figures` is not: its vision and path figures take a second of numpy)."""
        return {
            **_max_rms(self.D_drawing_mm, "D_drawing"),
            **_max_rms(self.D_drawing_robot_mm, "D_drawing_robot"),
            **_max_rms(self.D_part_mm, "D_part"),
        }

    def figures(self, tracking_max_mm: float | None) -> dict[str, object]:
        def stats(v: list[float], key: str) -> dict[str, float | None]:
            return {**_max_rms(v, key), f"{key}_p95_mm": _r(percentile(v, 95.0))}

        vision, path = self.vision_mm, self.path_mm
        drawing = {}
        if self.drawing is not None:
            drawing = {
                **stats(self.D_drawing_mm, "D_drawing"),
                **stats(self.D_drawing_robot_mm, "D_drawing_robot"),
            }
        return {
            **stats(self.D_part_mm, "D_part"),
            **stats(self.D_seen_mm, "D_part_robot"),
            **drawing,
            "budget": {
                "vision_max_mm": _r(max(vision)) if vision else None,
                "vision_mean_mm": _r(float(np.mean(vision))) if vision else None,
                "path_max_mm": _r(max(path)) if path else None,
                "tracking_max_mm": _r(tracking_max_mm),
            },
        }


def _max_rms(v: list[float], key: str) -> dict[str, float | None]:
    """``KEY_max_mm`` and ``KEY_rms_mm`` of ``v`` (None for none)."""
    return {
        f"{key}_max_mm": _r(max(v)) if v else None,
        f"{key}_rms_mm": _r(math.sqrt(sum(x * x for x in v) / len(v))) if v else None,
    }


def _r(x: float | None) -> float | None:
    return None if x is None else round(float(x), 4)
