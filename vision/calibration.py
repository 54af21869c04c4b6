"""A camera calibrated: its intrinsics and distortion from chessboard views, its pose over
the belt from a board laid on it (extrinsic), and both written to a calibration file."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vision.camera import CalibrationError, CameraModel

__all__ = [
    "Extrinsic",
    "board_pose_flat",
    "board_pose_from_points",
    "calibrate_chessboard",
    "calibrate_extrinsic",
    "write_calibration",
]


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
    obj = _board_points(pattern, square_m).astype(np.float32)
    obj_pts, img_pts, size = [], [], None
    for img in images:
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        if size is None:
            size = grey.shape[::-1]
        elif grey.shape[::-1] != size:
            raise CalibrationError("the calibration images differ in size")
        found, corners = cv2.findChessboardCorners(grey, pattern)
        if not found:
            continue
        corners = _refine_corners(grey, corners, pattern)
        obj_pts.append(obj)
        img_pts.append(corners)
    if len(obj_pts) < 3:
        raise CalibrationError(
            f"the chessboard ({pattern[0]} x {pattern[1]} inner corners) was found in "
            f"{len(obj_pts)} of {len(images)} images; at least 3 are needed"
        )
    rms, K, dist, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    return K, dist.ravel()[:5], float(rms), len(obj_pts)


def _refine_corners(grey: np.ndarray, corners: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """The corners to a fraction of a pixel (``cornerSubPix``), its window a sixth of the
    squares' size in the image: a 5 px window on 66 px squares left 0.39 px RMS against
    the true corners of a rendered board, an 11 px one 0.13 px."""
    grid = corners.reshape(pattern[1], pattern[0], 2)
    spacing = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))
    win = int(min(15, max(3, spacing / 6.0)))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)
    return cv2.cornerSubPix(grey, corners, (win, win), (-1, -1), criteria)


def _board_points(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """The inner corners in the board's frame: row by row, x along a row [m]."""
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float64)
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square_m
    return obj


def board_pose_from_points(
    origin_m: Sequence[float], along_row_m: Sequence[float], in_plane_m: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """The board's frame from three points the tool touched (cell frame [m]): the first
    inner corner, another corner of its row (the board's x), and any corner of another
    row (on the board's +y side). Returns ``(R_cell_board, p_cell_board_m)``."""
    p0, p1, p2 = (
        np.asarray(v, dtype=float).reshape(3) for v in (origin_m, along_row_m, in_plane_m)
    )
    x = p1 - p0
    if np.linalg.norm(x) < 1e-3:
        raise CalibrationError("the board's first two points are less than 1 mm apart")
    x /= np.linalg.norm(x)
    y = (p2 - p0) - np.dot(p2 - p0, x) * x
    if np.linalg.norm(y) < 1e-3:
        raise CalibrationError("the board's third point lies on the line of the first two")
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)]), p0


def board_pose_flat(origin_m: Sequence[float], yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """A board lying face up: its first inner corner at ``origin_m`` (cell frame [m]), its
    rows along the cell's x turned by ``yaw_rad`` about z. Returns ``(R_cell_board,
    p_cell_board_m)``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R, np.asarray(origin_m, dtype=float).reshape(3)


@dataclass(frozen=True)
class Extrinsic:
    """Where the camera is, from one view of a board at a known pose.

    Attributes:
        R_cell_cam: Rotation of the camera frame (OpenCV's) in the cell frame (3, 3).
        p_cell_cam_m: Camera centre in the cell frame [m].
        R_cell_board: The board's frame in the cell frame (3, 3).
        p_cell_board_m: Its first inner corner in the cell frame [m].
        rms_px: RMS reprojection error of the board's corners [px].
        corners: How many corners were used.
    """

    R_cell_cam: np.ndarray
    p_cell_cam_m: np.ndarray
    R_cell_board: np.ndarray
    p_cell_board_m: np.ndarray
    rms_px: float
    corners: int

    def moved_from(self, nominal: CameraModel) -> tuple[float, float]:
        """How far this pose is from ``nominal``'s: (distance [m], angle [rad])."""
        return _pose_distance(self.R_cell_cam, self.p_cell_cam_m, nominal)


def _pose_distance(R: np.ndarray, p: np.ndarray, nominal: CameraModel) -> tuple[float, float]:
    dR = nominal.R_cell_cam.T @ R
    angle = math.acos(max(-1.0, min(1.0, (np.trace(dR) - 1.0) / 2.0)))
    return float(np.linalg.norm(p - nominal.p_cell_cam_m)), angle


def calibrate_extrinsic(
    image: np.ndarray,
    nominal: CameraModel,
    pattern: tuple[int, int],
    square_m: float,
    R_cell_board: np.ndarray,
    p_cell_board_m: np.ndarray,
) -> Extrinsic:
    """The camera's pose from one view of a chessboard lying at a known pose (OpenCV's
    ``solvePnP`` with ``nominal``'s intrinsics).

    Which corner OpenCV numbers first, and which way its rows run, depends on the view
    (a board turned half a turn looks the same; a row order read the other way is the
    board seen from below): the four numberings are solved, and the one that puts the
    camera nearest ``nominal``'s pose is kept (the scene's look-at is good to far better
    than half a turn).

    Args:
        image: A grey or BGR view of the board, the calibration's size.
        nominal: The camera as the scene has it (intrinsics, and its pose, to choose).
        pattern: Inner corners per row and column.
        square_m: Side of a square [m].
        R_cell_board: The board's frame (x along its rows) in the cell frame.
        p_cell_board_m: Its first inner corner in the cell frame [m].
    """
    nominal.check_image(image)
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    found, corners = cv2.findChessboardCorners(grey, pattern)
    if not found:
        raise CalibrationError(
            f"no chessboard of {pattern[0]} x {pattern[1]} inner corners in the image"
        )
    corners = _refine_corners(grey, corners, pattern).reshape(-1, 2)
    obj = _board_points(pattern, square_m)
    R_cb_nom = np.asarray(R_cell_board, dtype=float)
    p_cb = np.asarray(p_cell_board_m, dtype=float).reshape(3)
    best: tuple[float, Extrinsic] | None = None
    grid = corners.reshape(pattern[1], pattern[0], 2)  # rows of pattern[0] corners
    numberings = (grid, grid[::-1, ::-1], grid[::-1, :], grid[:, ::-1])
    for img_pts in (np.ascontiguousarray(g).reshape(-1, 2) for g in numberings):
        ok, rvec, tvec = cv2.solvePnP(obj, img_pts, nominal.K, nominal.dist)
        if not ok:
            continue
        R_cam_board, _ = cv2.Rodrigues(rvec)
        R_cell_cam = R_cb_nom @ R_cam_board.T
        p_cell_cam = p_cb - R_cell_cam @ tvec.reshape(3)
        back, _ = cv2.projectPoints(obj, rvec, tvec, nominal.K, nominal.dist)
        rms = float(np.sqrt(np.mean(np.sum((back.reshape(-1, 2) - img_pts) ** 2, axis=1))))
        dist_m, angle = _pose_distance(R_cell_cam, p_cell_cam, nominal)
        score = dist_m + angle  # 1 m ~ 1 rad: the wrong numbering is off by pi
        ext = Extrinsic(R_cell_cam, p_cell_cam, R_cb_nom, p_cb, rms, len(img_pts))
        if best is None or score < best[0]:
            best = (score, ext)
    if best is None:
        raise CalibrationError("solvePnP found no pose for the board's corners")
    return best[1]


def write_calibration(
    path: Path,
    K: np.ndarray,
    dist: np.ndarray,
    size_px: tuple[int, int],
    rms_px: float,
    images: int,
    extrinsic: Extrinsic | None = None,
) -> None:
    """Save a calibration as the TOML file a scene's ``[camera] calibration`` names
    (with ``extrinsic``, the camera's pose too: the scene's look-at is then not used)."""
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
    if extrinsic is not None:
        text += _extrinsic_toml(extrinsic)
    Path(path).write_text(text, encoding="utf-8")


def _extrinsic_toml(e: Extrinsic) -> str:
    def matrix(m: np.ndarray) -> str:
        return "[" + ", ".join("[" + ", ".join(f"{v:.9f}" for v in row) + "]" for row in m) + "]"

    def vector(v: np.ndarray) -> str:
        return "[" + ", ".join(f"{x:.7f}" for x in np.asarray(v).ravel()) + "]"

    return (
        "\n[extrinsic]\n"
        "# The camera's pose in the cell frame (the arm's base frame at q7 = 0), from one\n"
        "# view of a chessboard at the pose below (OpenCV solvePnP).\n"
        f"R_cell_cam = {matrix(e.R_cell_cam)}\n"
        f"p_cell_cam_m = {vector(e.p_cell_cam_m)}\n"
        f"board_R_cell = {matrix(e.R_cell_board)}  # the board's x, y, z as columns\n"
        f"board_origin_m = {vector(e.p_cell_board_m)}  # its first inner corner\n"
        f"reprojection_px = {e.rms_px:.6g}  # RMS over {e.corners} corners\n"
    )
