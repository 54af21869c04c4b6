"""Camera calibration from chessboard views made with a known camera, saved to a file the
scene names, and loaded back into the scene's camera model."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from scenes import movable_text
from twin.cli import main
from twin.files.scene import load_scene
from twin.files.toml import DataFileError
from vision.camera import CalibrationError

SIZE = (1280, 960)
K_TRUE = np.array([[1100.0, 0.0, 640.5], [0.0, 1105.0, 478.0], [0.0, 0.0, 1.0]])
DIST_TRUE = np.array([-0.12, 0.05, 0.001, -0.0008, 0.0])
PATTERN, SQUARE_M, SQUARE_PX = (9, 6), 0.025, 40


def _views(n: int) -> list[np.ndarray]:
    """Chessboard images as the known camera sees them: the board's homography, then the
    lens distortion applied by remapping."""
    rng = np.random.default_rng(1)
    cells = np.indices((PATTERN[1] + 1, PATTERN[0] + 1)).sum(axis=0) % 2
    board = (np.kron(cells, np.ones((SQUARE_PX, SQUARE_PX))) * 255).astype(np.uint8)
    board = cv2.copyMakeBorder(board, 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255)
    scale = SQUARE_M / SQUARE_PX
    # texture pixels to board metres, the first inner corner at the origin
    T = np.array([[scale, 0, -80 * scale], [0, scale, -80 * scale], [0, 0, 1]])
    ys, xs = np.mgrid[0 : SIZE[1], 0 : SIZE[0]].astype(np.float32)
    pix = np.stack([xs.ravel(), ys.ravel()], 1).reshape(-1, 1, 2)
    norm = cv2.undistortPoints(pix, K_TRUE, DIST_TRUE).reshape(-1, 2)
    mapx = (norm[:, 0] * K_TRUE[0, 0] + K_TRUE[0, 2]).reshape(SIZE[1], SIZE[0]).astype(np.float32)
    mapy = (norm[:, 1] * K_TRUE[1, 1] + K_TRUE[1, 2]).reshape(SIZE[1], SIZE[0]).astype(np.float32)
    out = []
    for _ in range(n):
        # Views that together cover the image: the board's centre anywhere in it.
        R, _ = cv2.Rodrigues(rng.normal(0.0, 0.3, 3))
        centre = np.array([rng.uniform(-0.12, 0.12), rng.uniform(-0.09, 0.09), 0.0])
        z = rng.uniform(0.45, 0.6)
        half = np.array([PATTERN[0] - 1, PATTERN[1] - 1, 0.0]) * SQUARE_M / 2
        t = np.array([0.0, 0.0, z]) + centre * z / 0.5 - R @ half
        H = K_TRUE @ np.column_stack([R[:, 0], R[:, 1], t]) @ T
        ideal = cv2.warpPerspective(board, H, SIZE, borderValue=128)
        out.append(cv2.remap(ideal, mapx, mapy, cv2.INTER_LINEAR, borderValue=128))
    return out


def test_calibrate_command_and_scene_camera(tmp_path, capsys):
    names = []
    for i, img in enumerate(_views(14)):
        names.append(str(tmp_path / f"board{i}.png"))
        cv2.imwrite(names[-1], img)
    calib = tmp_path / "camera.toml"
    argv = ["calibrate", *names, "--pattern", "9x6", "--square-mm", "25", "-o", str(calib)]
    assert main(argv) == 0
    assert "reprojection" in capsys.readouterr().out
    text = movable_text("paper_sim.toml")
    camera = f"""
[camera]
position_m = [0.0, 0.6, 0.8]
target_m = [0.0, 0.6, 0.0]
fov_deg = 40.0
size_px = [{SIZE[0]}, {SIZE[1]}]
calibration = "{calib.name}"
"""
    scene_path = tmp_path / "calibrated.toml"
    scene_path.write_text(text + camera)
    model = load_scene(scene_path).camera.model()
    # Compare the models where it matters, where they send image points, over the part of
    # the image the boards covered (its corners are extrapolation for any calibration).
    for frac, tol_px in ((0.5, 0.5), (0.8, 2.0)):
        xs = np.linspace(640 - 640 * frac, 640 + 639 * frac, 9)
        ys = np.linspace(480 - 480 * frac, 480 + 479 * frac, 7)
        pts = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 1, 2).astype(np.float64)
        ours = cv2.undistortPoints(pts, model.K, model.dist)
        true = cv2.undistortPoints(pts, K_TRUE, DIST_TRUE)
        assert np.abs(ours - true).max() * K_TRUE[0, 0] < tol_px
    # A calibration for another image size is refused by name.
    scene_path.write_text(text + camera.replace(f"[{SIZE[0]}, {SIZE[1]}]", "[640, 480]"))
    with pytest.raises(DataFileError, match="calibrate in this camera mode"):
        load_scene(scene_path)


def test_calibration_needs_the_board_in_three_views(tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    argv = ["calibrate", str(blank)] * 1 + ["--pattern", "9x6", "--square-mm", "25"]
    assert main([*argv, "-o", str(tmp_path / "c.toml")]) == 1
    assert "at least 3" in capsys.readouterr().err


def test_the_rays_of_a_pinhole_are_undistort_points_own_to_the_bit():
    """A camera without distortion takes its rays without cv2.undistortPoints (a tenth of
    its time), and they are its figures to the last bit; with distortion, its own. Turned
    into the cell frame in the same pass: within an ulp of numpy's product; and where
    they meet a plane, numpy's figures to the bit."""
    from vision.camera import CameraModel, _rays_of

    rng = np.random.default_rng(3)
    pts = rng.uniform(-50.0, 1400.0, (5000, 2))
    pinhole = CameraModel.look_at((0.1, 0.2, 0.6), (0.12, 0.18, 0.0), (0, 1, 0), 38.0, SIZE)
    lens = CameraModel(K_TRUE, DIST_TRUE, SIZE, pinhole.R_cell_cam, pinhole.p_cell_cam_m)
    fx, fy, cx, cy = pinhole.K[0, 0], pinhole.K[1, 1], pinhole.K[0, 2], pinhole.K[1, 2]
    unturned = _rays_of(pts, fx, fy, cx, cy, np.eye(3))
    norm = cv2.undistortPoints(pts.reshape(-1, 1, 2), pinhole.K, pinhole.dist).reshape(-1, 2)
    assert np.array_equal(unturned[:, :2], norm) and np.all(unturned[:, 2] == 1.0)
    for cam in (pinhole, lens):
        norm = cv2.undistortPoints(pts.reshape(-1, 1, 2), cam.K, cam.dist).reshape(-1, 2)
        want = np.column_stack([norm, np.ones(len(pts))]) @ cam.R_cell_cam.T
        rays = cam._rays(pts)
        np.testing.assert_allclose(rays, want, rtol=0.0, atol=4.5e-16)  # (2 ulp of 1)
        t = (0.01 - cam.p_cell_cam_m[2]) / rays[:, 2]
        assert np.array_equal(cam._on_plane(rays, 0.01), cam.p_cell_cam_m + t[:, None] * rays)
    with pytest.raises(CalibrationError, match="behind"):
        pinhole._on_plane(pinhole._rays(pts), 0.7)
    with pytest.raises(CalibrationError, match="parallel"):
        pinhole._on_plane(np.array([[1.0, 0.0, 0.5], [1.0, 0.0, 0.0]]), 0.0)
