"""Benchmark of one full control cycle (PD sample, two IK solves, indicators, relay) on
the paper_sim scene, through the Python faces and as the twin's period runs it (with the
event detector, one compiled call), against PyBullet's calculateInverseKinematics on the
same arm in the same run (two of its solves would be the peer's cycle).

Run: .venv/bin/python benchmarks/bench_cycle.py
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from control.events import EventDetector  # noqa: E402
from control.path import SplinePath  # noqa: E402
from control.period import P_Q7_REF, STOP, ControlPeriod  # noqa: E402
from control.program_device import ProgramDevice  # noqa: E402
from control.stream_core import DONE  # noqa: E402
from scenes import SCENES_DIR  # noqa: E402
from twin.case.loop import build_cycle, initial_config  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.sim.urdf import arm_urdf  # noqa: E402


def _program_device(scene, config) -> ProgramDevice:
    """A PD on the scene's whole path, finished."""
    path = SplinePath()
    for seg in scene.segments:
        path.append(seg.waypoints)
    path.finish()
    c = scene.control
    return ProgramDevice(path, c.tool_speed_m_s, c.dt_s, config, c.speed_ramp_s)


def main() -> int:
    scene = load_scene(SCENES_DIR / "paper_sim.toml")
    c = scene.control
    config = initial_config(scene)
    times, refs = [], []
    perf = time.perf_counter
    rounds = 3  # the whole path three times: one burst of the VM does not move the median
    for _ in range(rounds):
        pd = _program_device(scene, config)
        cycle = build_cycle(scene, config, hold_q7=False)
        q7 = q7_ref = scene.q7_start_m
        while True:
            t0 = perf()
            out_pd = pd.step()
            out = cycle.step(out_pd.sample, q7, q7_ref)
            times.append(perf() - t0)
            refs.append(out_pd.sample)
            if out.q is None or out_pd.done:
                break
            q7 = q7_ref = out.q7_ref_m
    us = np.asarray(times) * 1e6
    # the same as the twin's loop runs it: the PD, the cycle and the event detector in
    # one compiled call a period (control.period.ControlPeriod)
    period_times = []
    for _ in range(rounds):
        pd = _program_device(scene, config)
        detector = EventDetector(scene.limits, scene.robot.qd_max_rad_s, c.dt_s, scene.events)
        period = ControlPeriod(pd, build_cycle(scene, config, hold_q7=False), detector)
        q7 = q7_ref = scene.q7_start_m
        k = 0
        while True:
            t0 = perf()
            bits = period.step(k * c.dt_s, q7, q7_ref)
            period_times.append(perf() - t0)
            if bits & (STOP | DONE):
                break
            q7 = q7_ref = float(period.per[P_Q7_REF])
            k += 1
    us_period = np.asarray(period_times) * 1e6

    cid = pb.connect(pb.DIRECT)
    with tempfile.TemporaryDirectory() as tmp:
        urdf = Path(tmp) / "arm.urdf"
        urdf.write_text(arm_urdf(scene.robot.geometry))
        body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
    pb_times = []
    for smp in refs[:: max(1, len(refs) // 500)]:
        a, b = np.asarray(smp.a), np.asarray(smp.b)
        m = np.column_stack([np.cross(a, b), a, b])
        quat = Rotation.from_matrix(m).as_quat().tolist()
        t0 = perf()
        pb.calculateInverseKinematics(body, 6, list(smp.r), quat, physicsClientId=cid)
        pb_times.append(perf() - t0)
    pb.disconnect(cid)
    pb_us = statistics.median(pb_times) * 1e6
    med, p99 = float(np.median(us)), float(np.percentile(us, 99))
    print(f"scene paper_sim, {len(us)} cycles ({rounds} rounds), python {sys.version.split()[0]}")
    print(f"full control cycle: median {med:.2f} us, p99 {p99:.2f} us, max {us.max():.1f} us")
    print(f"against the real controller's period 7.1 ms: {7100 / p99:.0f}x headroom at p99")
    print(
        f"the same with the event detector, as the twin's period runs it (one compiled "
        f"call): median {np.median(us_period):.2f} us, p99 {np.percentile(us_period, 99):.2f} us"
    )
    print(f"pybullet calculateInverseKinematics (default settings): median {pb_us:.2f} us")
    print(f"ratio: two pybullet solves / our whole cycle = {2 * pb_us / med:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
