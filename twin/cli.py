"""The ``twincell`` command line."""

from __future__ import annotations

import signal

if __name__ == "__mp_main__":  # pragma: no cover (a spawned child of a run, importing it)
    # A child started by spawn (the recording, the planner) imports the run's main module
    # first, for seconds of numpy and numba: a terminal's Ctrl-C, which reaches the whole
    # process group, would land in those imports as a traceback. The run's main process
    # ends its children; they ignore the run's signals from here on.
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_sig, signal.SIG_IGN)
elif __name__ == "__main__":  # pragma: no cover (python -m twin.cli: as the twincell entry)
    from twin.launch import quiet_start

    quiet_start()

import argparse  # noqa: E402
import sys  # noqa: E402
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from hardware.realtime import DEFAULT_PRIORITY
from twin.cli_camera import add_calibrate, add_plan
from twin.cli_campaigns import add_faults, add_mismatch
from twin.cli_parts import add_part, add_parts
from twin.cli_study import add_study
from twin.recording import DEFAULT_HZ
from twin.signals import FLAG, SignalStopError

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
        "--q7",
        choices=("relay", "planned", "both"),
        help=(
            "how q7 moves besides the held baseline: relay (the paper's system case), "
            "planned (planned ahead over the known path, the relay its guard: the planned "
            "case) or both, side by side (default: the scene's [control] q7_mode)"
        ),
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
    p.set_defaults(func=_cmd_run)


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
    for add in (
        _add_robot,
        _add_run,
        add_plan,
        _add_inspect,
        add_calibrate,
        add_faults,
        add_mismatch,
        add_part,
        add_parts,
        add_study,
    ):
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
    except SignalStopError as e:  # (the record is written: the run says how it ended)
        print(f"twincell: the run ended early: {e}; its record is kept", file=sys.stderr)
        return FLAG.exit_code() or 143
    except TwincellError as e:
        print(f"twincell: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("twincell: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
