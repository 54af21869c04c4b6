"""``twincell calibrate``: a camera's intrinsics from chessboard views, or its pose over
the belt from one view of a board laid on it, written to a calibration file."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from control.errors import TwincellError

__all__ = ["add_calibrate"]


def _pattern(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError as e:
        raise TwincellError(
            f"--pattern: expected COLSxROWS inner corners, e.g. 9x6, got {text!r}"
        ) from e
    return cols, rows


def _mm_list(text: str, n: int, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.replace(";", ",").split(",")]
    except ValueError as e:
        raise TwincellError(
            f"{what}: expected {n} numbers separated by commas, got {text!r}"
        ) from e
    if len(values) != n:
        raise TwincellError(f"{what}: expected {n} numbers, got {len(values)} in {text!r}")
    return values


def _cmd_calibrate(args: argparse.Namespace) -> int:
    """Chessboard views to a camera calibration file."""
    import cv2

    from vision.calibration import calibrate_chessboard, write_calibration

    pattern = _pattern(args.pattern)
    if args.extrinsic:
        return _calibrate_extrinsic(args, pattern)
    images = []
    for name in args.images:
        img = cv2.imread(name, cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise TwincellError(f"{name}: not an image OpenCV can read")
        images.append(img)
    K, dist, rms, used = calibrate_chessboard(images, pattern, args.square_mm / 1000.0)
    size = (images[0].shape[1], images[0].shape[0])
    write_calibration(Path(args.output), K, dist, size, rms, used)
    print(
        f"calibrated on {used} of {len(images)} views: fx {K[0, 0]:.1f} fy {K[1, 1]:.1f} "
        f"cx {K[0, 2]:.1f} cy {K[1, 2]:.1f} px, reprojection {rms:.3f} px -> {args.output}"
    )
    return 0


def _calibrate_extrinsic(args: argparse.Namespace, pattern: tuple[int, int]) -> int:
    """``calibrate --extrinsic``: the camera's pose from one view of a board on the belt."""
    import math

    import cv2

    from twin.files.scene import load_scene
    from vision.calibration import (
        board_pose_flat,
        board_pose_from_points,
        calibrate_extrinsic,
        write_calibration,
    )

    if len(args.images) != 1:
        raise TwincellError(
            f"calibrate --extrinsic: one view of the board, got {len(args.images)} images"
        )
    if args.scene is None:
        raise TwincellError("calibrate --extrinsic needs --scene (its camera's intrinsics)")
    if (args.board_points is None) == (args.board_pose is None):
        raise TwincellError(
            "calibrate --extrinsic: give the board's pose, by --board-points (three points "
            "the tool touched) or --board-pose (lying flat), one of the two"
        )
    scene = load_scene(Path(args.scene))
    if scene.camera is None:
        raise TwincellError(f"{scene.path}: the scene has no [camera]")
    if args.board_points is not None:
        pts = _mm_list(args.board_points, 9, "--board-points")
        R_board, p_board = board_pose_from_points(
            *(np.asarray(pts[i : i + 3]) / 1000.0 for i in (0, 3, 6))
        )
    else:
        x, y, z, yaw = _mm_list(args.board_pose, 4, "--board-pose")
        R_board, p_board = board_pose_flat(np.array([x, y, z]) / 1000.0, math.radians(yaw))
    name = args.images[0]
    image = cv2.imread(name, cv2.IMREAD_COLOR)
    if image is None:
        raise TwincellError(f"{name}: not an image OpenCV can read")
    nominal = scene.camera.model()
    ext = calibrate_extrinsic(image, nominal, pattern, args.square_mm / 1000.0, R_board, p_board)
    write_calibration(
        Path(args.output), nominal.K, nominal.dist, nominal.size_px, 0.0, 0, extrinsic=ext
    )
    moved, angle = ext.moved_from(nominal)
    x, y, z = ext.p_cell_cam_m * 1000.0
    print(
        f"camera at ({x:.1f}, {y:.1f}, {z:.1f}) mm, {moved * 1000:.1f} mm and "
        f"{math.degrees(angle):.2f} deg from the scene's; reprojection {ext.rms_px:.3f} px over "
        f"{ext.corners} corners -> {args.output} (name it in the scene's [camera] calibration)"
    )
    return 0


def add_calibrate(sub: argparse._SubParsersAction) -> None:
    """``twincell calibrate``."""
    p = sub.add_parser(
        "calibrate",
        help="camera intrinsics from chessboard views, or its pose (--extrinsic)",
        description=(
            "Calibrate a camera from views of a chessboard (OpenCV calibrateCamera) and "
            'write the file a scene\'s [camera] names with calibration = "FILE". With '
            "--extrinsic: one view of the board lying on the belt at a known pose gives "
            "the camera's pose in the cell (solvePnP, with the scene's intrinsics); the "
            "file then holds the intrinsics, the pose, the board's pose and the "
            "reprojection error, and a scene naming it uses that pose instead of its "
            "look-at (the twin renders from it too). Use a board that fills most of the "
            "view: one view of a small board leaves its tilt and its shift hard to tell "
            "apart (measured on the twin: a board over half the view, 0.6-1.2 mm and "
            "0.05-0.11 deg; over three quarters, 0.15-0.27 mm and 0.01-0.02 deg)."
        ),
    )
    p.add_argument("images", nargs="+", metavar="IMAGE", help="views of the board (3 or more)")
    p.add_argument("--pattern", required=True, help="inner corners per row x column, e.g. 9x6")
    p.add_argument("--square-mm", type=float, required=True, help="side of a square [mm]")
    p.add_argument("-o", "--output", required=True, metavar="FILE.toml", help="calibration file")
    p.add_argument(
        "--extrinsic",
        action="store_true",
        help="the camera's pose from one IMAGE of the board at a known pose (see below)",
    )
    p.add_argument("--scene", help="with --extrinsic: the scene whose camera is calibrated")
    p.add_argument(
        "--board-points",
        metavar="X,Y,Z,X,Y,Z,X,Y,Z",
        help=(
            "with --extrinsic: three points the tool touched, cell frame [mm]: the board's "
            "first inner corner, another corner of its row, a corner of another row "
            "(--board-points=... when the first is negative)"
        ),
    )
    p.add_argument(
        "--board-pose",
        metavar="X,Y,Z,YAW",
        help=(
            "with --extrinsic: the board lying face up, its first inner corner at X,Y,Z "
            "[mm] (cell frame), its rows along x turned YAW [deg] about z (write "
            "--board-pose=-930,710,3,4 when X is negative)"
        ),
    )
    p.set_defaults(func=_cmd_calibrate)
