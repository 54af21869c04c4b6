"""``twincell robot``: a robot description shown, and its IK checked against its FK."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

__all__ = ["add_robot"]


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


def add_robot(sub: argparse._SubParsersAction) -> None:
    """``twincell robot``."""
    p = sub.add_parser("robot", help="show robot descriptions and check their kinematics")
    p.add_argument("files", nargs="+", metavar="ROBOT.toml", help="robot description files")
    p.add_argument("--samples", type=int, default=1000, help="random poses to check (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(func=_cmd_robot)
