"""``twincell run`` and ``twincell inspect``: a scene run into a run folder
(:func:`twin.run_scene`, its options from the flags), and a run folder's report."""

from __future__ import annotations

import argparse
from pathlib import Path

from hardware.realtime import DEFAULT_PRIORITY
from twin.cli.terminal import show_lines
from twin.recording import DEFAULT_HZ

__all__ = ["add_inspect", "add_run", "run_options"]


def run_options(args: argparse.Namespace):
    """The :class:`twin.runs.options.RunOptions` that ``twincell run``'s flags say."""
    from twin.runs.options import RunOptions

    return RunOptions(
        kinematic=args.kinematic,
        exact_model=args.exact_model,
        gui=args.gui,
        robot=args.robot,
        conveyor=args.conveyor,
        clear_faults=args.clear_faults,
        camera=args.camera,
        parts=args.parts,
        q7=args.q7,
        held=args.held,
        jobs=args.jobs,
        realtime=args.realtime,
        rt_priority=args.rt_priority,
        mcap=args.mcap,
        mcap_hz=args.mcap_hz,
        live=args.live,
        live_host=args.live_host,
        live_port=args.live_port,
        parts_db=args.parts_db,
    )


def _cmd_run(args: argparse.Namespace) -> int:
    """Run a scene: the held-q7 baseline and the system, into a run folder."""
    from twin.runs.scene_run import run_scene

    options = run_options(args)
    progress = show_lines()
    run_scene(args.scene, args.output, options, on_progress=progress)
    return 0


def add_run(sub: argparse._SubParsersAction) -> None:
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
    _add_run_devices(p)
    _add_run_camera_and_cases(p)
    _add_run_outputs(p)
    p.set_defaults(func=_cmd_run)


def _add_run_devices(p: argparse.ArgumentParser) -> None:
    """``twincell run``'s devices in lockstep, and the loop's real-time scheduling."""
    p.add_argument(
        "--robot",
        metavar="URI",
        help=(
            "drive a real robot in lockstep with the twin: melfa://HOST:PORT (a CR750-D in "
            "real-time mode, see docs/hardware.md), or 'emulator' (one started here); the system "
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
        "--held",
        action="store_true",
        help="with --robot or --conveyor: also run the held-q7 case, in the twin alone",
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


def _add_run_camera_and_cases(p: argparse.ArgumentParser) -> None:
    """``twincell run``'s camera, its cases, its folder and its processes."""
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
        "--q7",
        choices=("relay", "planned", "both"),
        help=(
            "how q7 moves besides the held baseline: relay (the paper's system case), "
            "planned (planned ahead over the known path, the relay its guard: the planned "
            "case) or both, side by side (default: the scene's [control] q7_mode)"
        ),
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


def _add_run_outputs(p: argparse.ArgumentParser) -> None:
    """``twincell run``'s recording, live view and parts log."""
    p.add_argument(
        "--mcap",
        action=argparse.BooleanOptionalAction,
        default=True,
        help=(
            "write each case's recording, CASE.mcap, for Foxglove, Lichtblick and Rerun "
            "(the cell in 3D, the camera, the path, the signals, the events; default: on)"
        ),
    )
    p.add_argument(
        "--mcap-hz",
        type=float,
        default=DEFAULT_HZ,
        metavar="HZ",
        help=(
            f"the recording's rate of periods (default {DEFAULT_HZ:g}: every 5th period "
            "of the CR750-D's 7.1 ms; the CSV keeps every period)"
        ),
    )
    p.add_argument(
        "--parts-db",
        metavar="PATH",
        help=(
            "the parts log each part inspected against its drawing goes to, one row when "
            "it is done (SQLite; default: parts.sqlite beside the run folder, "
            "runs/parts.sqlite); see twincell parts"
        ),
    )
    p.add_argument(
        "--live",
        action="store_true",
        help=(
            "serve the system case's channels live to Foxglove over its WebSocket "
            "(open ws://HOST:PORT in Foxglove or Lichtblick), at most 30 periods a second; "
            "it only shows: nothing it receives reaches the cell"
        ),
    )
    p.add_argument(
        "--live-port",
        type=int,
        default=8765,
        metavar="PORT",
        help="with --live: the port (default 8765; 0: any free one, printed)",
    )
    p.add_argument(
        "--live-host",
        default="127.0.0.1",
        metavar="HOST",
        help="with --live: the address to bind (default 127.0.0.1: this machine only)",
    )


def _cmd_inspect(args: argparse.Namespace) -> int:
    """The contour-tracking report of a run folder."""
    from twin.report.page import inspect_run

    print(f"report: {inspect_run(Path(args.folder))}")
    return 0


def add_inspect(sub: argparse._SubParsersAction) -> None:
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
