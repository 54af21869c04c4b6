"""What planning q7 costs: a plan over the default job's contour against two `ik_batch`
calls over the same grid (the plan makes one of them itself: the rest is its indicators
and programme), and a control period with a plan against one with the relay, in the
same run.

The contour is the default job's first part's, as its kinematic run streams it (the
camera's path, from the run's CSV: the path frame's r, a, b at each period).

Run: .venv/bin/python benchmarks/bench_q7_plan.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from control.ik_batch import ik_batch  # noqa: E402
from control.q7_plan import AxisLimits, plan_grid, plan_q7, stations  # noqa: E402
from control.q7_programme import PlanWork  # noqa: E402
from twin.case.loop import initial_config  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402

SCENE = ROOT / "scenes" / "rv2fb_cell.toml"


def _contour(folder: Path) -> np.ndarray:
    """The first part's contour as the kinematic run streamed it: rows s, r, a, b."""
    summary = json.loads((folder / "summary.json").read_text())
    contour = summary["cases"]["system"]["contours"][0]
    s0, s1 = contour["s_m"]
    with open(folder / "system.csv") as f:
        rows = csv.DictReader(f)
        cols = ["s_m", "x_m", "y_m", "z_m", "ax", "ay", "az", "bx", "by", "bz"]
        out = [[float(r[c]) for c in cols] for r in rows if s0 <= float(r["s_m"]) <= s1]
    out = np.array(out)
    keep = np.concatenate([[True], np.diff(out[:, 0]) > 1e-9])  # (the periods it held)
    return out[keep]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    scene = load_scene(SCENE)
    config = initial_config(scene)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(SCENE), "--kinematic"]
        cmd += ["--no-mcap", "-o", str(folder)]
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        rows = _contour(folder)
    c, lim = scene.control, scene.limits
    axis = AxisLimits(lim.lower[6], lim.upper[6], c.v7_m_s, c.q7_accel_m_s2)
    grid = plan_grid(axis, nodes=c.plan_nodes)
    s, idx, t = stations(rows[:, 0], np.full(len(rows), c.tool_speed_m_s), grid.tau_s)
    st = rows[idx]
    nodes = np.arange(lim.lower[6], lim.upper[6] + 1e-12, grid.h_m)
    G, K = len(nodes), len(s)
    geom = scene.robot.geometry
    rb = scene.axis.to_base(st[:, 1:4], 0.0)[:, None, :] + scene.axis.sign * nodes[
        None, :, None
    ] * np.asarray(scene.axis.direction)
    rb = rb.reshape(-1, 3)
    ab = np.repeat(scene.axis.rotate(st[:, 4:7]), G, axis=0)
    bb = np.repeat(scene.axis.rotate(st[:, 7:10]), G, axis=0)

    work = PlanWork()  # (the tables a case's planner keeps from plan to plan)

    def plan():
        return plan_q7(
            geom, lim, config, c.thresholds, scene.axis, s, st[:, 1:4], st[:, 4:7],
            st[:, 7:10], t, 0.0, axis, grid, work=work,
        )  # fmt: skip

    plan(), ik_batch(geom, rb, ab, bb, config)  # (compiled, warm)
    t_plan, t_ik = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        p = plan()
        t_plan.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ik_batch(geom, rb, ab, bb, config)
        t_ik.append(time.perf_counter() - t0)
    mp, mi = statistics.median(t_plan), statistics.median(t_ik)
    print(f"rv2fb_cell's first contour: {len(rows)} samples, {K} stations x {G} q7 nodes")
    print(
        f"  plan: median {1e3 * mp:.1f} ms; ik_batch over the grid {1e3 * mi:.1f} ms; "
        f"plan / (2 ik_batch) = {mp / (2 * mi):.3f} (the issue's target: <= 1)"
    )
    print(
        f"  the plan: worst headroom {p.worst_headroom:+.4f}, travel {1e3 * p.travel_m:.1f} mm, "
        f"{p.reversals} reversals"
    )
    _period_cost(scene, config, p, args.repeat)


def _period_cost(scene, config, plan, repeat: int) -> None:
    """A control period's cost with the plan and with the relay, on the same path."""
    from control.events import EventDetector
    from control.period import ControlPeriod
    from control.program_device import ProgramDevice
    from twin.case.loop import build_cycle, scene_path

    c = scene.control
    costs = {True: [], False: []}
    for k in range(repeat):
        for planned in (True, False) if k % 2 == 0 else (False, True):
            pd = ProgramDevice(scene_path(scene), c.tool_speed_m_s, c.dt_s, config)
            det = EventDetector(scene.limits, scene.robot.qd_max_rad_s, c.dt_s, scene.events)
            period = ControlPeriod(pd, build_cycle(scene, config, False), det)
            if planned:
                lim = scene.limits
                period.plan(plan, AxisLimits(lim.lower[6], lim.upper[6], c.v7_m_s, 1.0))
            q7 = 0.0
            period.step(0.0, q7, q7)
            n = 20000
            t0 = time.perf_counter()
            for i in range(1, n):
                period.step(i * c.dt_s, q7, q7)
                q7 = period.per[18]
            costs[planned].append((time.perf_counter() - t0) / n)
    a, b = statistics.median(costs[True]), statistics.median(costs[False])
    print(
        f"  control period: with the plan {1e6 * a:.2f} us, with the relay {1e6 * b:.2f} us: "
        f"ratio {a / b:.3f} (the issue's target: <= 1.10)"
    )


if __name__ == "__main__":
    main()
