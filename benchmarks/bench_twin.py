"""Real-time factor of the dynamic twin on a scene (both cases, with drives, control cycle,
event detection and the CSV log): one case after the other, and side by side in two
processes as `twincell run` does on two cores; against PyBullet stepping the same world
alone in the same run; then where the time goes (cProfile of one system case).

Run: .venv/bin/python benchmarks/bench_twin.py [--scene scenes/paper_sim.toml] [--repeat 3]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as pb

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from control.path import SplinePath  # noqa: E402
from scenes import SCENES_DIR  # noqa: E402
from twin.case.loop import CASES, _CaseLoop, build_cycle, initial_config, run_case  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.plants.twin import TwinPlant  # noqa: E402
from twin.runfolder.layout import CaseLog  # noqa: E402
from twin.sim import drive_core  # noqa: E402

_SETUP = [0.0]  # the cases' time before their first period [s] (the start's wrapper)


def _timed_start(start):
    def wrapped(self, q7_m):
        t0 = time.perf_counter()
        try:
            return start(self, q7_m)
        finally:
            _SETUP[0] += time.perf_counter() - t0

    return wrapped


def _run_both(scene, config, folder: Path) -> tuple[float, float, int, float]:
    """Both cases one after the other: simulated and wall time [s], periods, and the
    wall time before the first periods (the path known from the start sampled, the
    plant started) [s]."""
    simulated = wall = 0.0
    periods = 0
    _SETUP[0] = 0.0
    for case in CASES:
        plant = TwinPlant(scene)
        t0 = time.perf_counter()
        with CaseLog(folder / f"{case}.csv") as log:
            res = run_case(scene, case, config, log, plant=plant)
        wall += time.perf_counter() - t0
        plant.close()
        simulated += res.duration_s
        periods += res.periods
    return simulated, wall, periods, _SETUP[0]


def _run_parallel(scene, config, folder: Path) -> tuple[float, float]:
    """Both cases side by side, each in its own process (`twincell run`'s way)."""
    import concurrent.futures
    import multiprocessing

    from twin.runs.side_by_side import run_twin_case

    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(len(CASES), mp_context=ctx) as pool:
        futures = [
            pool.submit(run_twin_case, str(scene.path), case, config, str(folder)) for case in CASES
        ]
        simulated = sum(f.result()["duration_s"] for f in futures)
    return simulated, time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=str(SCENES_DIR / "paper_sim.toml"))
    parser.add_argument("--repeat", type=int, default=3, help="runs of both cases (default 3)")
    args = parser.parse_args()
    scene = load_scene(Path(args.scene))
    config = initial_config(scene)
    with tempfile.TemporaryDirectory() as tmp:
        # The peers: the same world stepped by PyBullet alone, no drives, no control; and
        # the calls a physics step cannot do without (the state read, the torques given,
        # the step), and those with the model the drives' rotors need (the plant's mass
        # matrix and bias, and the told bodies' with a mismatch: twin.sim.dynamics,
        # compiled; PyBullet's calculateMassMatrix and calculateInverseDynamics of the
        # same bodies timed apart, for scale). Each is timed from
        # the path's first pose, the arm held there by its weight's torques (a falling arm
        # meets its limits, and PyBullet's step slows), three times over 1000 steps (the
        # median), just before and just after each repeat's runs: the ratios are each
        # repeat's period against the mean of its two (this machine's speed drifts by tens
        # of per cent within minutes).
        plant = TwinPlant(scene)
        cell = plant.cell
        cid = cell.cid
        path = SplinePath()
        path.append(scene.segments[0].waypoints)
        q7 = scene.q7_start_m
        q0 = build_cycle(scene, config, True).step(path.sample(0.0)[0], q7, q7).q

        def timed(body) -> float:
            runs = []
            for _ in range(3):
                cell.reset(q0, q7)
                q, qd = cell.sense()
                tau = cell.readings(q, qd)[14:21].tolist()  # h at rest: gravity
                t0 = time.perf_counter()
                for _ in range(1000):
                    body(tau)
                runs.append((time.perf_counter() - t0) / 1000 * 1e6)
            return statistics.median(runs)

        def calls(tau):
            cell.sense()
            cell.apply_world(tau)

        def with_model(tau):
            q, qd = cell.sense()
            cell.readings(q, qd)
            if cell.drives.needs_model and cell.told_differs:
                cell.readings(q, qd, told=True)
            cell.apply_world(tau)

        n_arm = 7 if cell.layout == drive_core.LAYOUT_RAIL else 6
        zeros = [0.0] * n_arm

        def with_pybullets_model(tau):  # the model as PyBullet would give it (for scale)
            q, qd = cell.sense()
            pb.calculateMassMatrix(cell.arm, q[:n_arm], physicsClientId=cid)
            pb.calculateInverseDynamics(cell.arm, q[:n_arm], qd[:n_arm], zeros, physicsClientId=cid)
            cell.apply_world(tau)

        def yardsticks() -> np.ndarray:
            bare = timed(lambda tau: pb.stepSimulation(physicsClientId=cid))
            return np.array([bare, timed(calls), timed(with_model), timed(with_pybullets_model)])

        substeps = plant.substeps
        rtf, per_period, loop_period, sticks = [], [], [], []
        _CaseLoop.start = _timed_start(_CaseLoop.start)
        for _ in range(args.repeat):
            before = yardsticks()
            simulated, wall, periods, setup = _run_both(scene, config, Path(tmp))
            sticks.append((before + yardsticks()) / 2)
            rtf.append(simulated / wall)
            per_period.append(wall / periods * 1e6)
            loop_period.append((wall - setup) / periods * 1e6)
        rtf_par, steps_par = [], []
        for _ in range(args.repeat):
            before = yardsticks()[0]
            simulated, wall = _run_parallel(scene, config, Path(tmp))
            steps_par.append((before + yardsticks()[0]) / 2)
            rtf_par.append(simulated / wall)
        plant.close()

        prof = cProfile.Profile()
        plant = TwinPlant(scene)
        prof.enable()
        res = run_case(scene, "system", config, plant=plant)
        prof.disable()
        plant.close()
    med_rtf, med_us = statistics.median(rtf), statistics.median(per_period)
    sticks_a = np.array(sticks)
    bare_us, calls_us, model_us, pb_model_us = np.median(sticks_a, axis=0)
    ratio = [p / (substeps * c) for p, c in zip(per_period, sticks_a[:, 1], strict=True)]
    ratio_model = [p / (substeps * m) for p, m in zip(per_period, sticks_a[:, 2], strict=True)]
    scaled = [r * s / 11.5 for r, s in zip(rtf_par, steps_par, strict=True)]
    print(f"scene {scene.name}: both cases, {args.repeat} runs, python {sys.version.split()[0]}")
    print(
        f"real-time factor, one case after the other: median {med_rtf:.2f} "
        f"(runs: {', '.join(f'{r:.2f}' for r in rtf)})"
    )
    print(
        f"real-time factor, side by side in two processes: median "
        f"{statistics.median(rtf_par):.2f} (runs: {', '.join(f'{r:.2f}' for r in rtf_par)}); "
        f"PyBullet's step then {statistics.median(steps_par):.1f} us, so on an 11.5 us-step "
        f"machine about {statistics.median(scaled):.1f} (target 20; all of the period "
        "scaled as the step)"
    )
    print(
        f"wall time per control period: median {med_us:.1f} us "
        f"({statistics.median(loop_period):.1f} us without the cases' set-up before "
        "their first period)"
    )
    print(f"pybullet stepSimulation alone, same world: {bare_us:.1f} us per step")
    print(f"ratio whole period / bare physics step: {med_us / bare_us:.1f}x")
    print(
        f"the calls a period cannot avoid ({substeps} x state read, torques, step): "
        f"{substeps * calls_us:.1f} us; ratio whole period / them, each repeat against its "
        f"own: median {statistics.median(ratio):.2f}x "
        f"(runs: {', '.join(f'{r:.2f}' for r in ratio)}; target 4x)"
    )
    print(
        f"with the rotors' model (twin.sim.dynamics) too: {substeps * model_us:.1f} us; "
        f"ratio median "
        f"{statistics.median(ratio_model):.2f}x (with PyBullet's calculateMassMatrix and "
        f"calculateInverseDynamics instead: {substeps * pb_model_us:.1f} us)"
    )
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(10)
    print(f"profile of one system case ({res.periods} periods), by own time:")
    lines = out.getvalue().splitlines()
    start = next(i for i, line in enumerate(lines) if "ncalls" in line)
    print("\n".join(line[:110] for line in lines[start : start + 11]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
