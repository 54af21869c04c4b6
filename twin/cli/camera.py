"""``twincell plan``: a picture, or a camera's, to a tool path file (and the part seen
inspected against its drawing); :mod:`twin.cli.parser` adds it to its parser (the
camera's calibration: :mod:`twin.cli.calibrate`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.errors import TwincellError

__all__ = ["add_plan"]


def _cmd_plan(args: argparse.Namespace) -> int:
    """Camera images to tool paths: a path file and an overlay per image."""
    import cv2

    from twin.files.scene import load_scene
    from vision.contours import find_parts
    from vision.plan import plan_image, write_overlay, write_path_file
    from vision.toolpath import contour_path_error

    scene = load_scene(Path(args.scene))
    cam = scene.camera
    if cam is None:
        raise TwincellError(f"{scene.path}: the scene has no [camera]; plan needs one")
    camera = cam.model()
    placed = _placed_part(scene, args.part)
    if args.z_mm is not None:
        z_top = args.z_mm / 1000.0
    elif placed is not None:
        z_top = placed.position_m[2] + placed.part.thickness_m
    else:
        raise TwincellError(
            f"{scene.path}: no [part] to take the top face's height from; give --z-mm"
        )
    if args.thickness_mm is not None:
        if args.thickness_mm < 0:
            raise TwincellError(f"plan: --thickness-mm must be 0 or more, got {args.thickness_mm}")
        thickness = args.thickness_mm / 1000.0
    else:
        thickness = placed.part.thickness_m if placed is not None else 0.0
    settings = _plan_settings(scene, placed, args)
    if bool(args.images) == bool(args.camera):
        raise TwincellError("plan: give camera images, or --camera SOURCE (one of the two)")
    if args.drawing and (placed is None or placed.check is None):
        which = "no [part]" if placed is None else f"its part {args.part or 1} has no drawing"
        raise TwincellError(
            f"plan --drawing: {scene.path} has {which} (a [[part]]'s drawing = FILE.dxf)"
        )
    if args.camera and args.drawing:
        raise TwincellError("plan: --drawing inspects images; with --camera, run the scene")
    if args.camera:
        return _plan_camera(args, scene, camera, z_top, thickness, settings)
    out = Path(args.output)
    single = len(args.images) == 1 and out.suffix == ".json"
    # the folder of the path files made (a path file's own folder too: -o runs/p.json on
    # a fresh clone, with no runs/ yet)
    (out.parent if single else out).mkdir(parents=True, exist_ok=True)
    failed = 0
    for name in args.images:
        image = cv2.imread(name, cv2.IMREAD_COLOR)
        if image is None:
            raise TwincellError(f"{name}: not an image OpenCV can read")
        found = find_parts(image)[0]
        contour_px, contour_m, segments = plan_image(
            image, camera, z_top, settings, found.outer, thickness
        )
        target = out if single else out / f"{Path(name).stem}.path.json"
        source = {"image": str(name), "scene": str(scene.path)}
        write_path_file(target, segments, contour_m, settings, source)
        stem = target.name.replace(".path.json", "").replace(".json", "")
        overlay = target.with_name(stem + ".overlay.png")
        write_overlay(overlay, image, camera, contour_px, segments, found.holes)
        n = len(segments[1].r) - 1
        err = contour_path_error(contour_m, segments, settings) * 1000.0
        print(
            f"{name}: contour of {len(contour_px)} points and {len(found.holes)} hole(s), "
            f"{n} spline pieces (within {err:.3f} mm of it) -> {target}, {overlay}"
        )
        if args.drawing:
            holes_m = tuple(camera.hole_to_part(h, z_top, thickness) for h in found.holes)
            stem_path = target.with_name(stem)
            failed += not _inspect_plan(placed, contour_m, holes_m, target, stem_path)
    return 4 if failed else 0


def _inspect_plan(placed, contour_m, holes_m, path_file: Path, stem: Path) -> bool:
    """The contour and holes seen against the scene part's drawing, as a run inspects
    them (the pose preferred, or judged at, where the scene puts the part): the verdict
    printed (and each finding out of tolerance), the inspection added to the path file,
    the profile beside it (STEM.profile.csv). Whether the part passed."""
    import json

    from twin.camera.against_drawing import check_seen_part, write_profile

    located = (placed.position_m[0], placed.position_m[1], placed.yaw_rad)
    result = check_seen_part(placed, contour_m, located, holes_m)
    summary = {**result.summary(), "drawing": placed.check.drawing.summary()}
    data = json.loads(path_file.read_text(encoding="utf-8"))
    data["inspection"] = summary
    path_file.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    profile = stem.with_name(stem.name + ".profile.csv")
    write_profile(profile, result)
    pose = summary["pose"]
    print(
        f"  against {placed.check.drawing.summary()['file']}: {summary['verdict']}, profile "
        f"{summary['profile_max_mm']:+.3f} mm at {summary['at_s_mm']:.1f} mm along it "
        f"({summary['at_entity']}), tolerance {summary['tolerance_mm']:g} mm; pose "
        f"({pose['x_mm']:.2f}, {pose['y_mm']:.2f}) mm {pose['yaw_deg']:.2f} deg"
        + (f"; {result.holes_in_words()}" if result.holes or result.extra_holes_m else "")
        + f" -> {profile}"
    )
    for finding in result.findings():
        print(f"  out of tolerance: {finding}")
    return summary["verdict"] == "pass"


def _placed_part(scene, number: int | None):
    """The scene's part ``--part`` names (from 1; default the first), or None without
    parts."""
    if number is None:
        return scene.parts[0] if scene.parts else None
    if not 1 <= number <= len(scene.parts):
        raise TwincellError(
            f"--part: {scene.path} has {len(scene.parts)} part(s), numbered from 1; got {number}"
        )
    return scene.parts[number - 1]


def _plan_settings(scene, placed, args: argparse.Namespace):
    """How the tool follows the contour: the scene's ``[vision]`` with the part's own
    program over it (as ``twincell run`` plans it), the flags given over both; without
    ``[vision]``, the paper's 39 even pieces and the flags."""
    import dataclasses

    from vision.toolpath import ToolPathSettings

    if args.pieces is not None and args.path_tolerance_mm is not None:
        raise TwincellError("plan: give --pieces or --path-tolerance-mm, not both")
    if args.turn_mm is not None and args.turn_mm < 0:
        raise TwincellError(f"plan: --turn-mm must be 0 or more, got {args.turn_mm}")
    if scene.vision is not None:
        base = scene.vision.tool_path(placed.tool if placed is not None else ())
    else:
        base = ToolPathSettings(pieces=39, approach_m=0.05)
    given = {
        "offset_m": args.offset_mm,
        "tilt_deg": args.tilt_deg,
        "height_m": args.height_mm,
        "approach_m": args.approach_mm,
        "turn_m": args.turn_mm,
    }
    over = {k: (v / 1000.0 if k.endswith("_m") else v) for k, v in given.items() if v is not None}
    if args.tilt_azimuth_deg is not None:
        over["tilt_mode"] = "fixed"
        over["tilt_azimuth_deg"] = args.tilt_azimuth_deg
    if args.pieces is not None:
        over["pieces"] = args.pieces
    if args.path_tolerance_mm is not None:
        over["pieces"] = None
        over["path_tolerance_m"] = args.path_tolerance_mm / 1000.0
    return dataclasses.replace(base, **over)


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


def add_plan(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument(
        "--drawing",
        action="store_true",
        help="inspect each contour seen against the scene part's drawing ([[part]] drawing, "
        "its tolerance and mode), as a run does: the verdict printed, the inspection in the "
        "path file, the profile beside it (NAME.profile.csv); exit 4 if a part fails",
    )
    p.add_argument(
        "--part",
        type=int,
        metavar="N",
        help="plan as for the scene's N-th [[part]] (from 1: its height, thickness and own "
        "tool program; default the first)",
    )
    p.add_argument(
        "--offset-mm",
        type=float,
        help="tool from the edge, out + (default: the scene's [vision], else 0)",
    )
    _add_plan_settings(p)
    p.set_defaults(func=_cmd_plan)


def _add_plan_settings(p: argparse.ArgumentParser) -> None:
    """``twincell plan``'s vision, path and output settings."""
    p.add_argument(
        "--pieces",
        type=int,
        help="evenly spaced spline pieces of the contour (39, the paper's; default: the "
        "scene's [vision] pieces or path_tolerance_mm, else 39)",
    )
    p.add_argument(
        "--path-tolerance-mm",
        type=float,
        help="instead of --pieces: as few knots as keep the spline within this of the "
        "contour (0.05 is a fine one; sharp corners then get knots close together)",
    )
    p.add_argument(
        "--tilt-deg",
        type=float,
        help="tool tilt from the vertical (default: the part's or the scene's [vision], else 0)",
    )
    p.add_argument(
        "--tilt-azimuth-deg",
        type=float,
        help="lean the tool towards this one direction of the cell, from x, all round the "
        "contour (tilt_mode fixed) instead of across the path (default: the part's or the "
        "scene's [vision], else across)",
    )
    p.add_argument(
        "--turn-mm",
        type=float,
        help="the tilt's direction turns through a corner over this much contour (default: "
        "the part's or the scene's [vision]; else 0 with --pieces, the spline's own heading, "
        "20 with --path-tolerance-mm)",
    )
    p.add_argument(
        "--height-mm",
        type=float,
        help="tool above the top face (default: the scene's [vision], else 0)",
    )
    p.add_argument(
        "--approach-mm",
        type=float,
        help="approach height (default: the scene's [vision], else 50)",
    )
    p.add_argument("--z-mm", type=float, help="top face height (default: from the scene's part)")
    p.add_argument(
        "--thickness-mm",
        type=float,
        help="the part's thickness, so that the sides the camera sees off its axis are not "
        "taken for the top (default: the scene's part's; 0 with no part)",
    )
