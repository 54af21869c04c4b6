"""What the joint shaping costs a period: the compiled ``JointShaper.step``
(control/shaping_core.py) against the Python it replaced (tests/shaping_reference.py),
both on the same references (the default job's arm, a wandering reference), alternately,
in the same run. Every lockstep period shapes once; the twin alone once too.

Run: .venv/bin/python benchmarks/bench_shaper.py [--periods 3000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from control.shaping import JointShaper  # noqa: E402
from tests.shaping_reference import PythonShaper  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.plants.base import LIMIT_MARGIN_RAD  # noqa: E402


def _per_step_us(shaper, refs: list[list[float]]) -> float:
    """The median CPU time of one step [us] over ``refs``."""
    shaper.reset(refs[0])
    times = []
    for r in refs:
        t0 = time.thread_time_ns()
        shaper.step(r)
        times.append(time.thread_time_ns() - t0)
    return statistics.median(times) / 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    scene = load_scene(ROOT / "scenes" / "rv2fb_cell.toml")
    robot, dt = scene.robot, scene.control.dt_s
    args = (robot.q_min_rad, robot.q_max_rad, robot.qd_max_rad_s, 0.2, dt)
    shapers = {
        "compiled": JointShaper(*args, margin_rad=LIMIT_MARGIN_RAD),
        "python": PythonShaper(*args, margin_rad=LIMIT_MARGIN_RAD),
    }
    rng = np.random.default_rng(1)
    centre = 0.5 * (np.array(robot.q_min_rad) + np.array(robot.q_max_rad))
    t = np.arange(a.periods) * dt
    w = rng.uniform(0.3, 1.5, 6)
    refs = (centre + 0.3 * np.sin(np.outer(t, w))).tolist()
    for s in shapers.values():  # (the compiled kernels loaded, the caches warm)
        _per_step_us(s, refs[:200])
    got: dict[str, list[float]] = {k: [] for k in shapers}
    for _ in range(a.repeats):
        for name, s in shapers.items():
            got[name].append(_per_step_us(s, refs))
    med = {k: statistics.median(v) for k, v in got.items()}
    for name, v in got.items():
        runs = ", ".join(f"{x:.1f}" for x in v)
        print(f"{name:9s} median {med[name]:7.2f} us a step  (runs: {runs})")
    ratio = med["python"] / med["compiled"]
    print(f"compiled is {ratio:.1f}x faster than the Python peer, in the same run")


if __name__ == "__main__":
    main()
