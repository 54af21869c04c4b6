"""Benchmark of the analytic IK against PyBullet's calculateInverseKinematics.

Run: .venv/bin/python benchmarks/bench_ik.py [--poses N]

Prints medians of: one ``ik`` solve (all six joints, one configuration); one control
cycle (``ControlCycle.step``: two solves, the indicators, the relay); two ``ik`` and two
indicator calls from Python; the batch variant's rate; and, measured in the same run on
the same arm (a URDF generated from the same geometry), PyBullet's ``stepSimulation``
(the yardstick of issue 17's targets: ik <= 0.15 step, a cycle <= 0.5 step, ik_batch
>= 100 solves per step) and its iterative IK with its time, its pose error, and the
ratios.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as pb

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from control import core  # noqa: E402
from control.cycle import AxisScheme, ControlCycle  # noqa: E402
from control.ik_batch import ik_batch  # noqa: E402
from control.indicators import Thresholds, indicators  # noqa: E402
from control.kinematics import fk, ik  # noqa: E402
from control.limits import JointLimits  # noqa: E402
from control.path import PathSample  # noqa: E402
from control.relay import Relay  # noqa: E402
from scenes import SCENES_DIR  # noqa: E402
from twin.files.robot import load_robot  # noqa: E402
from twin.sim.urdf import arm_urdf  # noqa: E402

_SHIFT = np.array([0.001, 0.0, 0.0])  # dq7 of the second solve [m]


def _median_us(fn, inputs, repeat: int) -> float:
    times = []
    for args in inputs:
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn(*args)
        times.append((time.perf_counter() - t0) / repeat)
    return statistics.median(times) * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=500, help="random poses (default 500)")
    parser.add_argument("--robot", default=str(SCENES_DIR / "robots" / "paper_sim_arm.toml"))
    args = parser.parse_args()

    robot = load_robot(Path(args.robot))
    geom = robot.geometry
    limits = JointLimits(robot.q_min_rad + (-2.0,), robot.q_max_rad + (2.0,))
    rng = np.random.default_rng(0)
    q_true = rng.uniform(-0.9 * np.pi, 0.9 * np.pi, (args.poses, 6))
    q_true[:, 2] = -rng.uniform(0.3, 2.8, args.poses) - geom.theta  # elbow of K = (., -1, .)
    q_true[:, 4] = np.abs(q_true[:, 4]) + 0.1  # wrist of K = (., ., 1)
    poses = [fk(geom, q) for q in q_true]
    frames = [(p.r, p.a, p.b) for p in poses]
    configs = []
    for q in q_true:
        radial = geom.L2 * math.cos(q[1]) - geom.d23 * math.sin(q[1] + q[2])
        radial += geom.L3 * math.cos(q[1] + q[2])
        configs.append((0 if radial > 0 else 1, -1, 1))

    inputs = [(geom, r, a, b, k) for (r, a, b), k in zip(frames, configs, strict=True)]
    t_ik = _median_us(ik, inputs, 200)

    def cycle(geom, r, a, b, k):
        q = ik(geom, r, a, b, k)
        qp = ik(geom, r - _SHIFT, a, b, k)
        indicators(geom, limits, q, 0.0)
        indicators(geom, limits, qp, 0.001)

    t_cycle = _median_us(cycle, inputs, 100)

    ccycle = ControlCycle(
        geom, limits, Thresholds(), (0, -1, 1),
        AxisScheme("rail", (1.0, 0.0, 0.0), tuple(map(tuple, np.eye(3))), (0.0, 0.0, 0.0)),
        Relay(0.1), 0.001, 0.001,
    )  # fmt: skip
    samples = [(PathSample(tuple(r), tuple(a), tuple(b), 0.0), 0.0, 0.0) for r, a, b in frames]
    t_step_cycle = _median_us(ccycle.step, samples, 100)
    # the same cycle as the twin's period runs it: its compiled core, no Python face
    # (control.period.control_period calls it so, after the PD's reference)
    W, relay = ccycle.kernel_data()
    kernel = [(W, np.array(f), relay, 0.0, 0.0) for f in frames]
    t_core_cycle = _median_us(core.cycle_step, kernel, 100)

    R = np.array([f[0] for f in frames])
    A = np.array([f[1] for f in frames])
    B = np.array([f[2] for f in frames])
    reps = max(1, 200_000 // len(R))
    R, A, B = np.tile(R, (reps, 1)), np.tile(A, (reps, 1)), np.tile(B, (reps, 1))
    rates = []
    for _ in range(7):
        t0 = time.perf_counter()
        ik_batch(geom, R, A, B, (0, -1, 1))
        rates.append(len(R) / (time.perf_counter() - t0))
    batch_rate = statistics.median(rates)

    # PyBullet on the same arm.
    cid = pb.connect(pb.DIRECT)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm.urdf"
        path.write_text(arm_urdf(geom))
        body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
    tcp = 6
    lower = list(robot.q_min_rad)
    upper = list(robot.q_max_rad)
    ranges = [hi - lo for lo, hi in zip(lower, upper, strict=True)]
    pb_times, pb_err_r, pb_err_a = [], [], []
    for (r, a, b), q in zip(frames, q_true, strict=True):
        m = np.column_stack([np.cross(a, b), a, b])
        quat = _quat_from_matrix(m)
        rest = (q + rng.normal(0, 0.3, 6)).tolist()
        for j in range(6):
            pb.resetJointState(body, j, rest[j], physicsClientId=cid)
        t0 = time.perf_counter()
        sol = pb.calculateInverseKinematics(
            body,
            tcp,
            r.tolist(),
            quat,
            lowerLimits=lower,
            upperLimits=upper,
            jointRanges=ranges,
            restPoses=rest,
            maxNumIterations=100,
            residualThreshold=1e-9,
            physicsClientId=cid,
        )
        pb_times.append(time.perf_counter() - t0)
        got = fk(geom, np.asarray(sol))
        pb_err_r.append(float(np.linalg.norm(got.r - r)))
        pb_err_a.append(float(np.linalg.norm(got.a - a)))
    t_pb = statistics.median(pb_times) * 1e6
    # the yardstick: one physics step of the same arm, held by nothing, under gravity
    pb.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
    pb.setJointMotorControlArray(
        body, list(range(6)), pb.VELOCITY_CONTROL, forces=[0.0] * 6, physicsClientId=cid
    )
    steps = []
    for _ in range(21):
        t0 = time.perf_counter()
        for _ in range(200):
            pb.stepSimulation(physicsClientId=cid)
        steps.append((time.perf_counter() - t0) / 200)
    t_step = statistics.median(steps) * 1e6
    pb.disconnect(cid)

    ours_err = max(float(np.linalg.norm(fk(geom, ik(*inp)).r - inp[1])) for inp in inputs[:200])
    print(f"robot: {robot.name}, {len(inputs)} poses, python {sys.version.split()[0]}")
    print(f"ik, one solve (6 joints, one K):        median {t_ik:8.2f} us")
    print(f"control cycle's worth (2 ik + 2 J):      median {t_cycle:8.2f} us")
    print(f"ik_batch rate:                           median {batch_rate / 1e6:8.2f} M solves/s")
    print(f"pybullet calculateInverseKinematics:     median {t_pb:8.2f} us")
    print(
        f"pose error: ours max {ours_err:.2e} m; pybullet median "
        f"{statistics.median(pb_err_r):.2e} m, max {max(pb_err_r):.2e} m, "
        f"a-error median {statistics.median(pb_err_a):.2e}"
    )
    print(f"ControlCycle.step (2 solves, J, relay):  median {t_step_cycle:8.2f} us")
    print(f"its compiled core, core.cycle_step:      median {t_core_cycle:8.2f} us")
    print(f"pybullet stepSimulation, same arm:       median {t_step:8.2f} us")
    print(f"ik / step:                               {t_ik / t_step:8.3f}   (target <= 0.15)")
    print(
        f"control cycle / step:                    {t_step_cycle / t_step:8.3f}   (target <= 0.5)"
    )
    print(f"core.cycle_step / step:                  {t_core_cycle / t_step:8.3f}")
    print(
        f"ik_batch solves per step's time:         {batch_rate * t_step * 1e-6:8.1f}"
        "   (target >= 100)"
    )
    print(f"ratio pybullet / ours (one solve):       {t_pb / t_ik:8.1f}x")
    print(f"ratio pybullet / ik_batch per pose:      {t_pb * 1e-6 * batch_rate:8.1f}x")
    return 0


def _quat_from_matrix(m: np.ndarray) -> list[float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
    q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
    q[i] = s / 4
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    return q


if __name__ == "__main__":
    sys.exit(main())
