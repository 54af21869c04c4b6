"""Where the camera is: a chessboard lying on the belt at a pose the test knows, rendered by
the twin's camera from a pose the test knows (not the scene's look-at), gives that pose
back through ``solvePnP`` (``twincell calibrate --extrinsic``); a scene naming the file
uses the pose, and the twin renders from it."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from twin.cli import main
from twin.files.scene import load_scene
from twin.sim.bullet import pb
from twin.sim.cell import Cell
from vision.calibration import board_pose_flat, board_pose_from_points, calibrate_extrinsic
from vision.camera import CalibrationError

from .cellscenes import part_scene_text, write_scene

# A board that fills most of the view (420 x 315 mm of 580 x 440): one view of it pins
# the camera down; a 9 x 6 board of 30 mm squares (half the view) was measured at 0.6-1.2
# mm and 0.05-0.11 deg from three true poses, this one at 0.15-0.27 mm, 0.01-0.02 deg.
PATTERN = (11, 8)
SQUARE_M = 0.035
BELT_TOP_M = 0.0  # the scene's part lies at z = 0: the belt's top
BOARD_ORIGIN_M = (-0.975, 0.675, BELT_TOP_M + 0.003)  # its first inner corner (3 mm plate)
BOARD_YAW_DEG = 4.0
Q_ARM = (-2.5, -1.2, 1.0, 0.0, 0.5, 0.0)  # the arm turned away, out of the view
# The camera as it really is: 14 mm and about 2.5 deg away from the scene's look-at
TRUE_EYE_M = (-0.792, 0.806, 0.61)
TRUE_TARGET_M = (-0.77, 0.79, 0.0)


def _add_board(cid: int, origin_m, yaw_rad: float) -> None:
    """A white plate with black squares on it (0.1 mm proud), the first inner corner at
    ``origin_m``, rows along x turned ``yaw_rad``."""
    nx, ny = PATTERN
    R, p = board_pose_flat(origin_m, yaw_rad)
    quat = [0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)]

    def box(centre_board, half, rgba) -> None:
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=cid
        )
        pos = p + R @ np.asarray(centre_board)
        pb.createMultiBody(0.0, -1, vis, pos.tolist(), quat, physicsClientId=cid)

    w = (nx + 3) * SQUARE_M
    h = (ny + 3) * SQUARE_M
    centre = ((nx - 1) * SQUARE_M / 2, (ny - 1) * SQUARE_M / 2, -0.0015)
    box(centre, [w / 2, h / 2, 0.0015], [1.0, 1.0, 1.0, 1.0])
    for a in range(nx + 1):
        for b in range(ny + 1):
            if (a + b) % 2 == 0:
                c = ((a - 0.5) * SQUARE_M, (b - 0.5) * SQUARE_M, 0.00005)
                box(c, [SQUARE_M / 2, SQUARE_M / 2, 0.00005], [0.02, 0.02, 0.02, 1.0])


def _render_board(scene) -> np.ndarray:
    with Cell(scene, scene.twin) as cell:
        cell.show_part(None)
        cell.reset(Q_ARM, 0.0)
        _add_board(cell.cid, BOARD_ORIGIN_M, math.radians(BOARD_YAW_DEG))
        return cell.render()[:, :, ::-1].copy()


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    """The scene (its camera at the nominal look-at), the camera as it truly is, and the
    board seen from the true pose."""
    folder = tmp_path_factory.mktemp("extrinsic")
    text = part_scene_text("lplate", position=(-0.8, 0.8, 0.0), size_px=(1280, 960))
    scene = load_scene(write_scene(folder, "cam", text))
    true_cam = dataclasses.replace(scene.camera, position_m=TRUE_EYE_M, target_m=TRUE_TARGET_M)
    image = _render_board(dataclasses.replace(scene, camera=true_cam))
    return folder, text, scene, true_cam.model(), image


def _pose_error(R, p, truth) -> tuple[float, float]:
    dR = truth.R_cell_cam.T @ R
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(dR) - 1.0) / 2.0))))
    return float(np.linalg.norm(p - truth.p_cell_cam_m)) * 1000.0, angle


def test_the_board_at_a_known_pose_gives_the_cameras_pose_within_1_mm_and_a_tenth_deg(views):
    _, _, scene, truth, image = views
    nominal = scene.camera.model()
    moved_mm, moved_deg = _pose_error(nominal.R_cell_cam, nominal.p_cell_cam_m, truth)
    assert moved_mm > 10.0 and moved_deg > 2.0  # the look-at is not the answer
    R_board, p_board = board_pose_flat(BOARD_ORIGIN_M, math.radians(BOARD_YAW_DEG))
    ext = calibrate_extrinsic(image, nominal, PATTERN, SQUARE_M, R_board, p_board)
    err_mm, err_deg = _pose_error(ext.R_cell_cam, ext.p_cell_cam_m, truth)
    assert err_mm < 1.0 and err_deg < 0.1, (err_mm, err_deg)
    assert ext.corners == PATTERN[0] * PATTERN[1]
    assert ext.rms_px < 0.5


def test_three_touched_points_give_the_same_pose_as_the_flat_board(views):
    _, _, scene, truth, image = views
    R, p = board_pose_flat(BOARD_ORIGIN_M, math.radians(BOARD_YAW_DEG))
    along = p + R @ np.array([10 * SQUARE_M, 0.0, 0.0])
    other_row = p + R @ np.array([3 * SQUARE_M, 5 * SQUARE_M, 0.0])
    R2, p2 = board_pose_from_points(p, along, other_row)
    assert np.allclose(R2, R) and np.allclose(p2, p)
    ext = calibrate_extrinsic(image, scene.camera.model(), PATTERN, SQUARE_M, R2, p2)
    err_mm, err_deg = _pose_error(ext.R_cell_cam, ext.p_cell_cam_m, truth)
    assert err_mm < 1.0 and err_deg < 0.1, (err_mm, err_deg)


def test_a_board_turned_half_a_turn_is_numbered_from_its_other_end_and_still_solved(views):
    """The same view with the board's pose given from its far corner (x and y reversed):
    OpenCV numbers the corners the same way; the numbering that fits the nominal pose is
    kept, and the answer is the same camera."""
    _, _, scene, truth, image = views
    R, p = board_pose_flat(BOARD_ORIGIN_M, math.radians(BOARD_YAW_DEG))
    far = p + R @ np.array([(PATTERN[0] - 1) * SQUARE_M, (PATTERN[1] - 1) * SQUARE_M, 0.0])
    R_turned = R @ np.diag([-1.0, -1.0, 1.0])
    ext = calibrate_extrinsic(image, scene.camera.model(), PATTERN, SQUARE_M, R_turned, far)
    err_mm, err_deg = _pose_error(ext.R_cell_cam, ext.p_cell_cam_m, truth)
    assert err_mm < 1.0 and err_deg < 0.1, (err_mm, err_deg)


def test_calibrate_extrinsic_writes_a_file_the_scene_uses_and_the_twin_renders_from(views, capsys):
    folder, text, scene, truth, image = views
    view_file = folder / "board.png"
    cv2.imwrite(str(view_file), image)
    calib = folder / "camera_pose.toml"
    x, y, z = (v * 1000.0 for v in BOARD_ORIGIN_M)
    rc = main(
        [
            "calibrate",
            "--extrinsic",
            str(view_file),
            "--scene",
            str(folder / "cam.toml"),
            "--pattern",
            "11x8",
            "--square-mm",
            str(SQUARE_M * 1000.0),
            f"--board-pose={x},{y},{z},{BOARD_YAW_DEG}",
            "-o",
            str(calib),
        ]
    )
    assert rc == 0
    assert "reprojection" in capsys.readouterr().out
    assert "[extrinsic]" in calib.read_text()
    named = text + 'calibration = "camera_pose.toml"\n'  # [camera] is the text's last table
    calibrated = load_scene(write_scene(folder, "calibrated", named))
    model = calibrated.camera.model()
    err_mm, err_deg = _pose_error(model.R_cell_cam, model.p_cell_cam_m, truth)
    assert err_mm < 1.0 and err_deg < 0.1, (err_mm, err_deg)
    # the twin now looks from there: its render of the board is the true camera's view
    again = _render_board(calibrated)
    seen, twin_seen = _corners(image), _corners(again)
    shift = np.linalg.norm(seen - twin_seen, axis=1)
    assert shift.max() < 0.5, shift.max()
    nominal_view = _corners(_render_board(scene))  # from the look-at, the board is elsewhere
    assert np.linalg.norm(nominal_view - seen, axis=1).min() > 5.0


def _corners(image: np.ndarray) -> np.ndarray:
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    ok, corners = cv2.findChessboardCorners(grey, PATTERN)
    assert ok
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    return cv2.cornerSubPix(grey, corners, (11, 11), (-1, -1), criteria).reshape(-1, 2)


def test_no_board_in_view_and_a_degenerate_pose_are_refused(views):
    _, _, scene, _, image = views
    blank = np.full_like(image, 128)
    R, p = board_pose_flat(BOARD_ORIGIN_M, 0.0)
    with pytest.raises(CalibrationError, match="no chessboard"):
        calibrate_extrinsic(blank, scene.camera.model(), PATTERN, SQUARE_M, R, p)
    with pytest.raises(CalibrationError, match="on the line"):
        board_pose_from_points((0, 0, 0), (0.1, 0, 0), (0.2, 0, 0))
