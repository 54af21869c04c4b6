"""The ``twincell`` command line."""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from control.errors import TwincellError

__all__ = ["main"]


def _version() -> str:
    try:
        return version("twincell")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _cmd_robot(args: argparse.Namespace) -> int:
    """Print a robot description and check its IK against its FK on random poses."""
    from control.kinematics import fk, ik_all
    from twin.robot import load_robot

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

    p = sub.add_parser("robot", help="show robot descriptions and check their kinematics")
    p.add_argument("files", nargs="+", metavar="ROBOT.toml", help="robot description files")
    p.add_argument("--samples", type=int, default=1000, help="random poses to check (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(func=_cmd_robot)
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
