"""``twincell check``: a real cell commissioned without motion (:mod:`twin.commissioning`):
one verdict a line, exit 0 only when nothing failed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["add_check"]

DEFAULT_SCENE = "scenes/rv2fb_cell.toml"


def _cmd_check(args: argparse.Namespace) -> int:
    from twin.commissioning.cell import check_cell
    from twin.commissioning.verdicts import all_pass, table
    from twin.files.scene import load_scene

    scene = load_scene(Path(args.scene))
    verdicts = check_cell(scene, args.robot, args.conveyor, args.camera, Path(args.output))
    ok = all_pass(verdicts)
    if args.json:
        json.dump(
            {"scene": str(scene.path), "pass": ok, "verdicts": [v.as_dict() for v in verdicts]},
            sys.stdout,
            indent=1,
        )
        print()
    else:
        print(f"twincell check of {scene.path} (nothing is moved)")
        print(table(verdicts))
        failed = sum(v.status == "fail" for v in verdicts)
        warned = sum(v.status == "warn" for v in verdicts)
        print(
            "all pass" + (f" ({warned} warnings)" if warned else "")
            if ok
            else f"{failed} failed" + (f", {warned} warnings" if warned else "")
        )
    return 0 if ok else 1


def add_check(sub: argparse._SubParsersAction) -> None:
    """``twincell check``."""
    p = sub.add_parser(
        "check",
        help="commission a cell without moving it: each device answering, this machine's rights",
        description=(
            "Check a real cell before anything moves: the controller's program answering "
            "(MXT command 0 only: no move is ever sent), its counters, the robot's joints "
            "against the scene's limits, the TCP, the move the run would make to the "
            "path's start; the conveyor board's firmware against the cell's drive file, "
            "its lines' CRC, the encoder, the home switch, a latched fault (the motor "
            "never enabled); the camera's frames against its calibration (one saved); "
            "this machine's SCHED_FIFO, memory locking and clock. One verdict a line; "
            "exit 0 only when nothing failed (warnings let a cell go on)."
        ),
    )
    p.add_argument(
        "scene",
        nargs="?",
        default=DEFAULT_SCENE,
        metavar="SCENE.toml",
        help=f"the cell's scene (default {DEFAULT_SCENE})",
    )
    p.add_argument("--robot", metavar="URI", help="melfa://HOST:PORT or emulator")
    p.add_argument(
        "--conveyor", metavar="URI", help="serial:///dev/ttyUSB0?baud=115200, or emulator"
    )
    p.add_argument("--camera", metavar="SOURCE", help="device:N, device:/dev/videoN or file:VIDEO")
    p.add_argument(
        "-o",
        "--output",
        default="runs",
        metavar="DIR",
        help="where the camera's frame is saved (default runs/)",
    )
    p.add_argument("--json", action="store_true", help="the verdicts as JSON, for scripts")
    p.set_defaults(func=_cmd_check)
