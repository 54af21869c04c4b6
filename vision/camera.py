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
from shapely.geometry import Polygon

from vision.contours import VisionError

__all__ = [
    "CalibrationError",
    "CameraModel",
    "Extrinsic",
    "board_pose_flat",
    "board_pose_from_points",
    "calibrate_chessboard",
    "calibrate_extrinsic",
    "write_calibration",
]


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
        pts = np.asarray(pts_px, dtype=np.float64).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pts, self.K, self.dist).reshape(-1, 2)
        return np.column_stack([norm, np.ones(len(norm))]) @ self.R_cell_cam.T

    def _on_plane(self, rays: np.ndarray, z_m: float) -> np.ndarray:
        """Where ``rays`` from the camera meet the plane z = ``z_m`` (N, 3) [m]."""
        dz = rays[:, 2]
        if np.any(np.abs(dz) < 1e-12):
            raise CalibrationError("a ray runs parallel to the part's plane")
        t = (z_m - self.p_cell_cam_m[2]) / dz
        if np.any(t <= 0):
            raise CalibrationError("the part's plane is behind the camera")
        return self.p_cell_cam_m + t[:, None] * rays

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
