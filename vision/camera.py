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

from vision.contours import VisionError

__all__ = ["CalibrationError", "CameraModel", "calibrate_chessboard", "write_calibration"]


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
    ) -> CameraModel:
        """An ideal pinhole (no distortion) looking from ``position_m`` at ``target_m``,
        ``fov_deg`` the vertical field of view: the twin's camera."""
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
        # (tests/test_camera_sources.py).
        K = np.array([[f, 0.0, w / 2.0], [0.0, f, h / 2.0 - 1.0], [0.0, 0.0, 1.0]])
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
        pts = np.asarray(pts_px, dtype=np.float64).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pts, self.K, self.dist).reshape(-1, 2)
        rays = np.column_stack([norm, np.ones(len(norm))]) @ self.R_cell_cam.T
        dz = rays[:, 2]
        if np.any(np.abs(dz) < 1e-12):
            raise CalibrationError("a ray runs parallel to the part's plane")
        t = (z_m - self.p_cell_cam_m[2]) / dz
        if np.any(t <= 0):
            raise CalibrationError("the part's plane is behind the camera")
        return self.p_cell_cam_m + t[:, None] * rays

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


def calibrate_chessboard(
    images: Sequence[np.ndarray], pattern: tuple[int, int], square_m: float
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Intrinsics and distortion from chessboard views (OpenCV's calibrateCamera).

    Args:
        images: Grey or BGR views of the board, all the same size.
        pattern: Inner corners per row and column.
        square_m: Side of a square [m].

    Returns:
        K (3, 3), the distortion (5,), the RMS reprojection error [px] and the number of
        views the board was found in.
    """
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square_m
    obj_pts, img_pts, size = [], [], None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    for img in images:
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        if size is None:
            size = grey.shape[::-1]
        elif grey.shape[::-1] != size:
            raise CalibrationError("the calibration images differ in size")
        found, corners = cv2.findChessboardCorners(grey, pattern)
        if not found:
            continue
        corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), criteria)
        obj_pts.append(obj)
        img_pts.append(corners)
    if len(obj_pts) < 3:
        raise CalibrationError(
            f"the chessboard ({pattern[0]} x {pattern[1]} inner corners) was found in "
            f"{len(obj_pts)} of {len(images)} images; at least 3 are needed"
        )
    rms, K, dist, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    return K, dist.ravel()[:5], float(rms), len(obj_pts)


def write_calibration(
    path: Path,
    K: np.ndarray,
    dist: np.ndarray,
    size_px: tuple[int, int],
    rms_px: float,
    images: int,
) -> None:
    """Save a calibration as the TOML file a scene's ``[camera] calibration`` names."""
    rows = ", ".join("[" + ", ".join(f"{v:.9g}" for v in row) + "]" for row in np.asarray(K))
    coeffs = ", ".join(f"{v:.9g}" for v in np.asarray(dist).ravel()[:5])
    text = (
        "# Camera calibration written by twincell calibrate (OpenCV calibrateCamera).\n"
        f"size_px = [{int(size_px[0])}, {int(size_px[1])}]\n"
        f"K = [{rows}]\n"
        f"dist = [{coeffs}]  # k1 k2 p1 p2 k3\n"
        f"rms_px = {rms_px:.6g}  # reprojection error\n"
        f"images = {int(images)}\n"
    )
    Path(path).write_text(text, encoding="utf-8")
