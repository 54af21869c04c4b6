"""The ``twincell`` command line."""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from hardware.realtime import DEFAULT_PRIORITY

__all__ = ["main"]


def _version() -> str:
    try:
        return version("twincell")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _cmd_robot(args: argparse.Namespace) -> int:
    """Print a robot description and check its IK against its FK on random poses."""
    from control.kinematics import fk, ik_all
    from twin.files.robot import load_robot

    for path in args.files:
        robot = load_robot(Path(path))
        g = robot.geometry
        print(f"{robot.name}: {robot.description}")
        print(f"  L1={g.L1} L2={g.L2} L3={g.L3} L4={g.L4} d23={g.d23} m, reach {g.reach_m:.4f} m")
        lims = ", ".join(
            f"q{i}[{np.degrees(lo):.0f},{np.degrees(hi):.0f}]"
            for i, (lo, hi) in enumerate(
                zip(robot.q_min_rad, robot.q_max_rad, strict=True), start=1
            )
        )
        print(f"  limits (deg): {lims}")
        rng = np.random.default_rng(args.seed)
        worst, n = 0.0, 0
        for _ in range(args.samples):
            pose = fk(g, rng.uniform(-np.pi, np.pi, 6))
            for q in ik_all(g, pose.r, pose.a, pose.b).values():
                back = fk(g, q)
                err = max(np.abs(back.r - pose.r).max(), np.abs(back.a - pose.a).max())
                worst, n = max(worst, float(err)), n + 1
        print(
            f"  FK->IK->FK on {args.samples} random poses, {n} solutions: worst error {worst:.2e}"
        )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    """Run a scene: the held-q7 baseline and the system, into a run folder."""
    from twin.runs.orchestrate import run_scene

    return run_scene(args)


def _cmd_inspect(args: argparse.Namespace) -> int:
    """The contour-tracking report of a run folder."""
    from twin.report.page import inspect_run

    print(f"report: {inspect_run(Path(args.folder))}")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    """Camera images to tool paths: a path file and an overlay per image."""
    import cv2

    from twin.files.scene import load_scene
    from vision.plan import plan_image, write_overlay, write_path_file
    from vision.toolpath import ToolPathSettings, contour_path_error

    scene = load_scene(Path(args.scene))
    cam = scene.camera
    if cam is None:
        raise TwincellError(f"{scene.path}: the scene has no [camera]; plan needs one")
    camera = cam.model()
    if args.z_mm is not None:
        z_top = args.z_mm / 1000.0
    elif scene.part is not None:
        z_top = scene.part.position_m[2] + scene.part.part.thickness_m
    else:
        raise TwincellError(
            f"{scene.path}: no [part] to take the top face's height from; give --z-mm"
        )
    if args.thickness_mm is not None:
        if args.thickness_mm < 0:
            raise TwincellError(f"plan: --thickness-mm must be 0 or more, got {args.thickness_mm}")
        thickness = args.thickness_mm / 1000.0
    else:
        thickness = scene.part.part.thickness_m if scene.part is not None else 0.0
    if args.pieces is not None and args.path_tolerance_mm is not None:
        raise TwincellError("plan: give --pieces or --path-tolerance-mm, not both")
    if args.turn_mm is not None and args.turn_mm < 0:
        raise TwincellError(f"plan: --turn-mm must be 0 or more, got {args.turn_mm}")
    settings = ToolPathSettings(
        offset_m=args.offset_mm / 1000.0,
        pieces=None if args.path_tolerance_mm is not None else (args.pieces or 39),
        path_tolerance_m=(args.path_tolerance_mm or 0.05) / 1000.0,
        tilt_deg=args.tilt_deg,
        height_m=args.height_mm / 1000.0,
        approach_m=args.approach_mm / 1000.0,
        turn_m=None if args.turn_mm is None else args.turn_mm / 1000.0,
    )
    if bool(args.images) == bool(args.camera):
        raise TwincellError("plan: give camera images, or --camera SOURCE (one of the two)")
    if args.camera:
        return _plan_camera(args, scene, camera, z_top, thickness, settings)
    out = Path(args.output)
    single = len(args.images) == 1 and out.suffix == ".json"
    if not single:
        out.mkdir(parents=True, exist_ok=True)
    for name in args.images:
        image = cv2.imread(name, cv2.IMREAD_COLOR)
        if image is None:
            raise TwincellError(f"{name}: not an image OpenCV can read")
        contour_px, contour_m, segments = plan_image(
            image, camera, z_top, settings, thickness_m=thickness
        )
        target = out if single else out / f"{Path(name).stem}.path.json"
        source = {"image": str(name), "scene": str(scene.path)}
        write_path_file(target, segments, contour_m, settings, source)
        overlay = target.with_name(
            target.name.replace(".path.json", "").replace(".json", "") + ".overlay.png"
        )
        write_overlay(overlay, image, camera, contour_px, segments)
        n = len(segments[1].r) - 1
        err = contour_path_error(contour_m, segments, settings) * 1000.0
        print(
            f"{name}: contour of {len(contour_px)} points, {n} spline pieces (within "
            f"{err:.3f} mm of it) -> {target}, {overlay}"
        )
    return 0


def _plan_camera(args, scene, camera, z_top: float, thickness: float, settings) -> int:
    """``twincell plan --camera``: the parts that arrive in a camera's view, planned."""
    from vision.arrival import ArrivalDetector, ArrivalSettings
    from vision.plan import plan_arrivals
    from vision.source import open_source

    if args.parts is not None and args.parts < 1:
        raise TwincellError(f"--parts: expected at least 1, got {args.parts}")
    cam = scene.camera
    arrival = scene.vision.arrival if scene.vision is not None else ArrivalSettings()
    folder = Path(args.output)

    def said(event) -> None:
        f = event.frame
        where = (
            ""
            if event.centroid_px is None
            else (f" at ({event.centroid_px[0]:.1f}, {event.centroid_px[1]:.1f}) px")
        )
        print(f"  frame {f.index} ({f.time_s:.2f} s): {event.kind}{where}", flush=True)

    with open_source(args.camera, (cam.width_px, cam.height_px), cam.fps, cam.exposure) as src:
        try:
            planned = plan_arrivals(
                src,
                ArrivalDetector(arrival),
                camera,
                z_top,
                settings,
                folder,
                args.parts,
                said,
                thickness_m=thickness,
            )
        except KeyboardInterrupt:
            print("interrupted (Ctrl-C): the parts planned so far are written")
            return 130
    for p in planned:
        x, y = p.centroid_m
        print(f"part {p.number}: at ({x * 1000:.1f}, {y * 1000:.1f}) mm -> {p.path_file}")
    print(f"{len(planned)} part(s) from {args.camera}, in {folder}")
    return 0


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

    from vision.camera import calibrate_chessboard, write_calibration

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
    from vision.camera import (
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


def _add_robot(sub: argparse._SubParsersAction) -> None:
    """``twincell robot``."""
    p = sub.add_parser("robot", help="show robot descriptions and check their kinematics")
    p.add_argument("files", nargs="+", metavar="ROBOT.toml", help="robot description files")
    p.add_argument("--samples", type=int, default=1000, help="random poses to check (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(func=_cmd_robot)


def _add_run(sub: argparse._SubParsersAction) -> None:
    """``twincell run``."""
    p = sub.add_parser(
        "run",
        help="run a scene: q7 held (baseline) and q7 moved by the system",
        description=(
            "Run a scene twice, with q7 held (the paper's baseline) and with the relay q7 "
            "controller, on the PyBullet twin (DC-motor drives, the deviation D of the "
            "actual TCP from the path), and write a run folder: held.csv and system.csv "
            "(one row per control period), events.jsonl, summary.json and figures."
        ),
    )
    p.add_argument("scene", metavar="SCENE.toml", help="scene file, e.g. scenes/paper_sim.toml")
    p.add_argument(
        "--kinematic",
        action="store_true",
        help="no twin: joints follow their references exactly (no dynamics)",
    )
    p.add_argument(
        "--exact-model",
        action="store_true",
        help=(
            "the twin's bodies exactly what its controllers are told: the scene's "
            "[twin.mismatch] (link masses, friction, payload, motor resistance drawn off "
            "the nominal) is not applied"
        ),
    )
    p.add_argument("--gui", action="store_true", help="open PyBullet's window (needs a display)")
    p.add_argument(
        "--robot",
        metavar="URI",
        help=(
            "drive a real robot in lockstep with the twin: melfa://HOST:PORT (a CR750-D in "
            "real-time mode, see README), or 'emulator' (one started here); the system "
            "case only"
        ),
    )
    p.add_argument(
        "--conveyor",
        metavar="URI",
        help=(
            "drive the conveyor board in lockstep with the twin: serial:///dev/ttyUSB0"
            "?baud=115200 (an Arduino Nano with hardware/conveyor_firmware), or 'emulator' "
            "(that firmware on an emulated board, started here); with or without --robot"
        ),
    )
    p.add_argument(
        "--clear-faults",
        action="store_true",
        help=(
            "with --conveyor: clear a fault the board latched in an earlier run (watchdog, "
            "limits, following error, stall, encoder) instead of refusing to start; only "
            "after looking at the belt for what stopped it"
        ),
    )
    p.add_argument(
        "--camera",
        metavar="SOURCE",
        default="twin",
        help=(
            "where the pictures come from: twin (default: the twin's camera, each part "
            "photographed [vision] capture_s after the scene says it arrives), or a real "
            "camera device:N | device:/dev/videoN, or a recording file:VIDEO_OR_PATTERN "
            "(replayed on the run's clock): nobody says when a part comes, each part that "
            "arrives in view and keeps still is planned from that frame, and the twin "
            "shows a copy of it (the seen contour, extruded) where the camera saw it"
        ),
    )
    p.add_argument(
        "--parts",
        type=int,
        metavar="N",
        help="with a real --camera: stop watching after N parts (a live camera: else Ctrl-C)",
    )
    p.add_argument(
        "--held",
        action="store_true",
        help="with --robot or --conveyor: also run the held-q7 case, in the twin alone",
    )
    p.add_argument(
        "-o", "--output", metavar="DIR", help="run folder (default: a new one under runs/)"
    )
    p.add_argument(
        "-j",
        "--jobs",
        type=int,
        metavar="N",
        help=(
            "processes for the twin's cases (default: 2 where there are two cores, so held "
            "and system run side by side; 1 runs them one after the other, with progress "
            "bars). Hardware and --gui runs are always sequential"
        ),
    )
    p.add_argument(
        "--realtime",
        action=argparse.BooleanOptionalAction,
        default=True,
        help=(
            "with --robot or --conveyor: run the lockstep loop under SCHED_FIFO with its "
            "memory locked, where the OS permits (root or CAP_SYS_NICE; one warning line "
            "where refused); summary.json says what was in force (default: on)"
        ),
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        default=DEFAULT_PRIORITY,
        metavar="N",
        help=f"the lockstep loop's SCHED_FIFO priority, 1..99 (default {DEFAULT_PRIORITY})",
    )
    p.set_defaults(func=_cmd_run)


def _add_plan(sub: argparse._SubParsersAction) -> None:
    """``twincell plan``."""
    p = sub.add_parser(
        "plan",
        help="camera images of parts to tool paths",
        description=(
            "Find the largest part in each image, map its contour to metres with the "
            "scene's camera, and write the tool path (a twincell-path/1 JSON file: the "
            "approach, the closed contour as spline knots with the tool's a and b, the "
            "return) and an overlay image with the contour and the path drawn on it."
        ),
    )
    p.add_argument("images", nargs="*", metavar="IMAGE", help="camera images (PNG, JPEG, ...)")
    p.add_argument(
        "--camera",
        metavar="SOURCE",
        help=(
            "watch a camera instead of images: device:N, device:/dev/videoN, or "
            "file:VIDEO_OR_PATTERN (a recording); each part that arrives in view (whole, "
            "and still for [vision] arrive_frames frames) is planned from the frame it "
            "arrived in: DIR/partN.path.json, .overlay.png, .frame.png. Ends at a "
            "recording's end, after --parts parts, or at Ctrl-C"
        ),
    )
    p.add_argument("--parts", type=int, metavar="N", help="with --camera: stop after N parts")
    p.add_argument("--scene", required=True, help="scene with the [camera] (and [part]) used")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="PATH",
        help="a .json file for one image, else a folder (IMAGE.path.json, IMAGE.overlay.png)",
    )
    p.add_argument("--offset-mm", type=float, default=0.0, help="tool from the edge, out + (0)")
    p.add_argument(
        "--pieces", type=int, help="evenly spaced spline pieces of the contour (39, the paper's)"
    )
    p.add_argument(
        "--path-tolerance-mm",
        type=float,
        help="instead of --pieces: as few knots as keep the spline within this of the "
        "contour (0.05 is a fine one; sharp corners then get knots close together)",
    )
    p.add_argument("--tilt-deg", type=float, default=0.0, help="tool tilt across the path (0)")
    p.add_argument(
        "--turn-mm",
        type=float,
        help="the tilt's direction turns through a corner over this much contour (default: "
        "0 with --pieces, the spline's own heading; 20 with --path-tolerance-mm)",
    )
    p.add_argument("--height-mm", type=float, default=0.0, help="tool above the top face (0)")
    p.add_argument("--approach-mm", type=float, default=50.0, help="approach height (50)")
    p.add_argument("--z-mm", type=float, help="top face height (default: from the scene's part)")
    p.add_argument(
        "--thickness-mm",
        type=float,
        help="the part's thickness, so that the sides the camera sees off its axis are not "
        "taken for the top (default: the scene's part's; 0 with no part)",
    )
    p.set_defaults(func=_cmd_plan)


def _add_inspect(sub: argparse._SubParsersAction) -> None:
    """``twincell inspect``."""
    p = sub.add_parser(
        "inspect",
        help="the contour-tracking report of a run folder",
        description=(
            "Make report.html in a run folder: the tool path coloured by its deviation D, "
            "D along the arc length for both cases, the joints with their limits, and the "
            "run's other figures, embedded in one page (PNG copies beside it). Works on "
            "an interrupted run with what was logged."
        ),
    )
    p.add_argument("folder", metavar="RUN_FOLDER", help="a folder twincell run wrote")
    p.set_defaults(func=_cmd_inspect)


def _cmd_faults(args: argparse.Namespace) -> int:
    """The fault campaign: faults.json and faults.html."""
    from twin.files.scene import load_scene
    from twin.report.faults import faults_page
    from twin.runs.faults import FAULTS, SHORT, run_campaign

    scene = load_scene(Path(args.scene))
    known = [f.name for f in FAULTS]
    faults = tuple(args.faults.split(",")) if args.faults else (SHORT if args.short else None)
    for name in faults or ():
        if name not in known:
            raise TwincellError(f"--faults: no fault {name!r}; known: {', '.join(known)}")
    points = (
        tuple(args.points.split(",")) if args.points else (("contour",) if args.short else None)
    )
    for name in points or ():
        if name not in ("approach", "contour", "switch"):
            raise TwincellError(f"--points: expected approach, contour, switch; got {name!r}")
    out = Path(args.output) if args.output else Path("runs") / f"{scene.name}-faults"
    runs = run_campaign(scene, out, faults, points, progress=lambda s: print(f"  {s}", flush=True))
    caught = sum(r.caught for r in runs)
    for r in runs:
        mark = "caught" if r.caught else "NOT CAUGHT"
        stop = "" if r.periods_to_stop is None else f", stopped {r.periods_to_stop} periods after"
        print(f"  {r.fault:<18} {r.point:<9} {mark}{stop}: {r.detail or 'completed'}")
        for e in r.pre_empted:
            print(f"  {'':<28} (run again: an earlier attempt ended first: {e})")
    print(f"{caught} of {len(runs)} caught; {out / 'faults.json'}, {faults_page(out)}")
    return 0 if caught == len(runs) else 3


def _add_faults(sub: argparse._SubParsersAction) -> None:
    """``twincell faults``."""
    p = sub.add_parser(
        "faults",
        help="the fault campaign: every fault class in lockstep with the emulated devices",
        description=(
            "Run the scene's system case in lockstep with the emulated robot and conveyor "
            "once per fault class and injection point (on the approach, on the contour, "
            "near a q7 switch), and write faults.json and faults.html: per fault and "
            "point, whether it was caught, the periods to the safe stop, the stop's peak "
            "speed and acceleration, how far the robot and the belt went after the fault, "
            "and whether every log row up to the stop is on disk. Exit code 3 when a "
            "fault was not caught. Run it before going to the real cell."
        ),
    )
    p.add_argument("scene", metavar="SCENE.toml", help="a scene with a robot controller")
    p.add_argument("-o", "--output", metavar="DIR", help="folder (default runs/NAME-faults)")
    p.add_argument("--faults", metavar="A,B", help="only these fault classes")
    p.add_argument("--points", metavar="P,Q", help="only these points: approach,contour,switch")
    p.add_argument(
        "--short", action="store_true", help="a short campaign: four classes, on the contour"
    )
    p.set_defaults(func=_cmd_faults)


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twincell",
        description=(
            "Contour following for a robot arm with one redundant linear axis (a rail or "
            "a conveyor), with a PyBullet digital twin of the cell."
        ),
    )
    parser.add_argument("--version", action="version", version=f"twincell {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in (_add_robot, _add_run, _add_plan, _add_inspect, _add_calibrate, _add_faults):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except TwincellError as e:
        print(f"twincell: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("twincell: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
