"""The camera model: intrinsics and distortion (OpenCV's pinhole with radial and
tangential terms), and the camera's pose over the conveyor plane, so image points map to
metres on the part's top surface.

Frames: the camera frame is OpenCV's (x right, y down, z along the view); ``R_cell_cam``
and ``p_cell_cam_m`` give it in the cell frame (the arm's base frame at q7 = 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numba import njit, types
from shapely.geometry import Polygon

from vision.contours import VisionError

__all__ = ["CalibrationError", "CameraModel"]


_SILHOUETTE_LEVELS = 9  # heights a silhouette is seen at, top to bottom


class CalibrationError(VisionError):
    """A calibration cannot be made, or does not fit the image it is used with."""


@dataclass(frozen=True)
class CameraModel:
    """A calibrated camera in the cell.

    Attributes:
        K: Intrinsic matrix (3, 3) [px].
        dist: Distortion coefficients (k1, k2, p1, p2, k3).
        size_px: Image size (width, height) the calibration is for.
        R_cell_cam: Rotation of the camera frame in the cell frame (3, 3).
        p_cell_cam_m: Camera centre in the cell frame [m].
    """

    K: np.ndarray
    dist: np.ndarray
    size_px: tuple[int, int]
    R_cell_cam: np.ndarray
    p_cell_cam_m: np.ndarray

    @classmethod
    def look_at(
        cls,
        position_m: Sequence[float],
        target_m: Sequence[float],
        up: Sequence[float],
        fov_deg: float,
        size_px: tuple[int, int],
        samples_per_px: int = 1,
    ) -> CameraModel:
        """An ideal pinhole (no distortion) looking from ``position_m`` at ``target_m``,
        ``fov_deg`` the vertical field of view: the twin's camera, its pictures rendered
        at ``samples_per_px`` times the size and each pixel the mean of its n x n."""
        p = np.asarray(position_m, dtype=float)
        forward = np.asarray(target_m, dtype=float) - p
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(up, dtype=float))
        if np.linalg.norm(right) < 1e-9:
            raise CalibrationError("the camera's up vector is along its view")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        w, h = size_px
        f = (h / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
        # Where the twin's renderer (PyBullet's TinyRenderer) puts the optical axis, in
        # OpenCV's pixel coordinates (pixel centres at integers): at column w/2 and row
        # h/2 - 1, not between the middle pixels (as if it sampled at pixel corners, its
        # rows counted from the bottom). Measured: an L plate's centroid seen 0.62 mm
        # off with (w/2 - 0.5, h/2 - 0.5), 0.01 mm with these; its contour's mean error
        # 0.46 -> 0.25 mm
        # (tests/test_camera_sources.py). Rendered n times the size, that is (n w / 2,
        # n h / 2 - 1) there, and a pixel's n x n samples centred on it: (x + 0.5) / n - 0.5
        n = samples_per_px
        cx, cy = w / 2.0 + 0.5 / n - 0.5, h / 2.0 - 0.5 / n - 0.5
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        R = np.column_stack([right, down, forward])
        return cls(K, np.zeros(5), (int(w), int(h)), R, p)

    def check_image(self, image: np.ndarray) -> None:
        """Raise :class:`CalibrationError` unless ``image`` has the calibrated size."""
        h, w = image.shape[:2]
        if (w, h) != tuple(self.size_px):
            raise CalibrationError(
                f"the calibration is for {self.size_px[0]} x {self.size_px[1]} px images, "
                f"this one is {w} x {h} px; calibrate for this camera mode"
            )

    def pixels_to_plane(self, pts_px: np.ndarray, z_m: float) -> np.ndarray:
        """Image points (N, 2) to the points (N, 3) of the plane z = ``z_m`` (cell
        frame) they see [m]."""
        return self._on_plane(self._rays(pts_px), z_m)

    def _rays(self, pts_px: np.ndarray) -> np.ndarray:
        """The cell-frame directions (N, 3) of the rays through image points (N, 2)."""
        pts = np.ascontiguousarray(pts_px, dtype=np.float64).reshape(-1, 2)
        if np.any(self.dist) or self.K[0, 1] != 0.0:
            pts = cv2.undistortPoints(pts.reshape(-1, 1, 2), self.K, self.dist).reshape(-1, 2)
            fx = fy = 1.0
            cx = cy = 0.0
        else:  # (no distortion: cv2.undistortPoints's own arithmetic, to the bit, at a
            # tenth of its time: (u - cx) times 1 / fx, its iterations adding 0)
            fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        return _rays_of(pts, fx, fy, cx, cy, np.ascontiguousarray(self.R_cell_cam))

    def _on_plane(self, rays: np.ndarray, z_m: float) -> np.ndarray:
        """Where ``rays`` from the camera meet the plane z = ``z_m`` (N, 3) [m]."""
        points, fault = _meeting(rays, np.ascontiguousarray(self.p_cell_cam_m, float), z_m)
        if fault == 1:
            raise CalibrationError("a ray runs parallel to the part's plane")
        if fault == 2:
            raise CalibrationError("the part's plane is behind the camera")
        return points

    def silhouette_to_part(
        self, pts_px: np.ndarray, z_top_m: float, thickness_m: float
    ) -> np.ndarray:
        """A part's outline (N, 3) on its top face z = ``z_top_m`` from its silhouette
        ``pts_px`` (a closed contour), for a part with vertical sides ``thickness_m``
        thick [m].

        Off the camera's axis the faces of the sides turned towards it are seen too, and
        the silhouette there is the bottom's edge, which the top's plane would put too
        far out. Seen on the top's plane the silhouette is the part swept towards the
        camera's foot; seen on the bottom's, swept away from it; on the planes between,
        partly either way: their intersection (at ``_SILHOUETTE_LEVELS`` heights) is the
        part's outline, exactly for a convex part. A concave corner that a ray from the
        camera passes in and out of within the thickness stays partly filled (measured:
        0.5 mm at the L plate's, 2.4 mm of side seen). 0 thick: the silhouette on the
        top's plane.
        """
        return self._through(pts_px, z_top_m, thickness_m, "intersection")

    def hole_to_part(self, pts_px: np.ndarray, z_top_m: float, thickness_m: float) -> np.ndarray:
        """A hole's outline (N, 3) on the part's top face z = ``z_top_m`` from where the
        belt shows through it, ``pts_px`` (a closed contour), for a part with vertical
        walls ``thickness_m`` thick [m].

        Off the camera's axis a ray passes through the hole only where it clears both
        openings: the wall turned towards the camera hides part of the hole. The seen hole
        on any plane between top and bottom lies inside the hole, so the hole is the union
        of those planes' (at ``_SILHOUETTE_LEVELS`` heights), exactly for a convex hole
        (the dual of :meth:`silhouette_to_part`). 0 thick: the contour on the top's plane.
        """
        return self._through(pts_px, z_top_m, thickness_m, "union")

    def _through(self, pts_px: np.ndarray, z_top_m: float, thickness_m: float, how: str):
        """The contour ``pts_px`` on the planes from the top ``z_top_m`` down through
        ``thickness_m`` (at ``_SILHOUETTE_LEVELS`` heights), their ``intersection`` or
        ``union`` (the largest piece), on the top's plane (N, 3) [m]."""
        rays = self._rays(pts_px)  # (undistorted once: only the plane changes)
        top = self._on_plane(rays, z_top_m)
        if not thickness_m > 0:
            return top
        shape = Polygon(top[:, :2]).buffer(0)
        for k in range(1, _SILHOUETTE_LEVELS):
            z = z_top_m - thickness_m * k / (_SILHOUETTE_LEVELS - 1)
            shape = getattr(shape, how)(Polygon(self._on_plane(rays, z)[:, :2]).buffer(0))
        if shape.geom_type == "MultiPolygon":
            shape = max(shape.geoms, key=lambda g: g.area)
        if shape.geom_type != "Polygon" or shape.is_empty:
            raise VisionError("the contour on the part's top and bottom planes has no overlap")
        ring = np.asarray(shape.exterior.coords)[:-1]
        return np.column_stack([ring, np.full(len(ring), z_top_m)])

    def project(self, points_m: np.ndarray) -> np.ndarray:
        """Cell-frame points (N, 3) [m] to image points (N, 2) [px]."""
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
        R_cam_cell = self.R_cell_cam.T
        rvec, _ = cv2.Rodrigues(R_cam_cell)
        tvec = -R_cam_cell @ self.p_cell_cam_m
        px, _ = cv2.projectPoints(pts, rvec, tvec, self.K, self.dist)
        return px.reshape(-1, 2)

    def to_dict(self) -> dict[str, object]:
        """For saving in a scene or calibration file."""
        return {
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "size_px": list(self.size_px),
            "R_cell_cam": self.R_cell_cam.tolist(),
            "p_cell_cam_m": self.p_cell_cam_m.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, object], where: Path | str = "calibration") -> CameraModel:
        try:
            K = np.asarray(data["K"], dtype=float)
            dist = np.asarray(data["dist"], dtype=float).ravel()
            size = tuple(int(v) for v in data["size_px"])  # type: ignore[union-attr]
            R = np.asarray(data["R_cell_cam"], dtype=float)
            p = np.asarray(data["p_cell_cam_m"], dtype=float)
        except (KeyError, TypeError, ValueError) as e:
            raise CalibrationError(f"{where}: malformed camera calibration ({e})") from e
        if K.shape != (3, 3) or R.shape != (3, 3) or p.shape != (3,) or len(size) != 2:
            raise CalibrationError(f"{where}: expected K and R of shape (3, 3), p of (3,)")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
            raise CalibrationError(f"{where}: R_cell_cam is not a rotation")
        return cls(K, dist, size, R, p)  # type: ignore[arg-type]


_F8C = types.Array(types.float64, 2, "C", readonly=True)
_F8V = types.Array(types.float64, 1, "C", readonly=True)


@njit(types.float64[:, ::1](_F8C, *(types.float64,) * 4, _F8C), cache=True)
def _rays_of(pts, fx, fy, cx, cy, R):  # pragma: no cover - compiled
    """The rays (N, 3) through the points ``pts`` (N, 2): ((u - cx) / fx, (v - cy) / fy,
    1) turned by ``R`` into the cell frame, in one pass (numpy's ``column_stack`` and
    product of the same, its sums in order: within an ulp of BLAS's)."""
    n = pts.shape[0]
    out = np.empty((n, 3))
    ix, iy = 1.0 / fx, 1.0 / fy
    for i in range(n):
        a = (pts[i, 0] - cx) * ix
        b = (pts[i, 1] - cy) * iy
        for j in range(3):
            out[i, j] = a * R[j, 0] + b * R[j, 1] + R[j, 2]
    return out


@njit(types.Tuple((types.float64[:, ::1], types.int64))(_F8C, _F8V, types.float64), cache=True)
def _meeting(rays, p, z):  # pragma: no cover - compiled
    """Where the ``rays`` from ``p`` meet the plane at height ``z``, and the fault: 0
    none, 1 a ray parallel to the plane, 2 the plane behind ``p`` (numpy's ``p + t
    rays``, t = (z - p_z) / dz)."""
    n = rays.shape[0]
    out = np.empty((n, 3))
    for i in range(n):  # (any parallel ray first, as numpy's test of them all)
        if abs(rays[i, 2]) < 1e-12:
            return out, 1
    for i in range(n):
        t = (z - p[2]) / rays[i, 2]
        if t <= 0:
            return out, 2
        for j in range(3):
            out[i, j] = p[j] + t * rays[i, j]
    return out, 0
