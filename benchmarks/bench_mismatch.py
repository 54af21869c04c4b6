"""Tracking on the twin when its bodies are not what its controllers are told: the
system case of a scene over N draws of ``[twin.mismatch]`` (seeds 1..N), for each
controller, against the same controller on the exact model (the yardstick, in the same
run) and against the paper's figure (paper_sim: D2 <= 0.65 mm).

Prints, per controller: D max on the exact model, then over the draws the worst, the
median, the spread (best to worst) and the worst's draw; and whether the held case still
fails as in the paper (one draw). Two processes, one draw each at a time.

Run: .venv/bin/python benchmarks/bench_mismatch.py [--scene scenes/paper_sim.toml]
     [--draws 20] [--controllers pid_dob,computed_torque]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import SCENES_DIR  # noqa: E402
from twin.files.drives import ModelMismatch  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.plants.twin import TwinPlant  # noqa: E402
from twin.runs.case import initial_config, run_case  # noqa: E402

PAPER_D2_MM = 0.65


def _scene(path: str, controller: str, seed: int | None):
    scene = load_scene(Path(path))
    drives = dataclasses.replace(scene.twin.drives, controller=controller)
    base = scene.twin.mismatch or ModelMismatch()
    mismatch = None if seed is None else dataclasses.replace(base, seed=seed)
    twin = dataclasses.replace(scene.twin, drives=drives, mismatch=mismatch)
    return dataclasses.replace(scene, twin=twin)


def one_run(path: str, controller: str, seed: int | None, case: str = "system") -> dict:
    """One case; its D figures and how it ended."""
    scene = _scene(path, controller, seed)
    plant = TwinPlant(scene)
    try:
        res = run_case(scene, case, initial_config(scene), plant=plant).summary()
    finally:
        plant.close()
    return {
        "seed": seed,
        "completed": res["completed"],
        "D_max_mm": res["D_max_mm"],
        "events": res["events_by_kind"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(SCENES_DIR / "paper_sim.toml"))
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--controllers", default="pid_dob,computed_torque")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    controllers = args.controllers.split(",")
    seeds = list(range(1, args.draws + 1))
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        jobs = {
            (c, s): pool.submit(one_run, args.scene, c, s)
            for c in controllers
            for s in [None, *seeds]
        }
        held = {c: pool.submit(one_run, args.scene, c, 1, "held") for c in controllers}
        results = {k: f.result() for k, f in jobs.items()}
        held_results = {c: f.result() for c, f in held.items()}
    print(
        f"scene {args.scene}: the system case, {args.draws} mismatch draws (seeds 1..{args.draws})"
    )
    for c in controllers:
        exact = results[(c, None)]
        draws = [results[(c, s)] for s in seeds]
        d = [r["D_max_mm"] for r in draws]
        worst = max(draws, key=lambda r: r["D_max_mm"])
        failed = [r["seed"] for r in draws if not r["completed"]]
        print(
            f"  {c:16s} exact model: D max {exact['D_max_mm']:.3f} mm | mismatch: worst "
            f"{max(d):.3f} mm (seed {worst['seed']}), median {statistics.median(d):.3f}, "
            f"best {min(d):.3f}, stdev {statistics.stdev(d) if len(d) > 1 else 0.0:.3f} | "
            f"worst / exact {max(d) / exact['D_max_mm']:.2f}x, worst / paper's "
            f"{PAPER_D2_MM} mm {max(d) / PAPER_D2_MM:.2f}x"
            + (f" | not completed: seeds {failed}" if failed else "")
        )
        h = held_results[c]
        print(f"  {c:16s} held case (seed 1): completed {h['completed']}, events {h['events']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
