"""The ``twincell`` command line."""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import PackageNotFoundError, version

from control.errors import TwincellError
from twin.cli.calibrate import add_calibrate
from twin.cli.camera import add_plan
from twin.cli.campaigns import add_faults, add_mismatch
from twin.cli.check import add_check
from twin.cli.parts import add_part, add_parts
from twin.cli.robot import add_robot
from twin.cli.run import add_inspect, add_run
from twin.cli.study import add_study
from twin.signals import FLAG, SignalStopError

__all__ = ["main"]


def _version() -> str:
    try:
        return version("twincell")
    except PackageNotFoundError:
        return "unknown (not installed)"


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
        add_robot,
        add_run,
        add_plan,
        add_inspect,
        add_calibrate,
        add_faults,
        add_mismatch,
        add_part,
        add_parts,
        add_study,
        add_check,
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
