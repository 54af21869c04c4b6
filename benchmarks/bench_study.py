"""A study's trials per minute on 1 and on 2 local workers, the same study and seed,
and whether their trials are identical (the study's results must not depend on the
workers). The study: paper_sim, kinematic, TPE over v7 and the first threshold in batches of 8 (each
trial the whole run, a few seconds); ``--mode dynamic`` runs the twin's trials instead.
The issue's target: 2 workers at least 1.7x the trials per minute of 1.

Run: .venv/bin/python benchmarks/bench_study.py [--trials 16] [--mode kinematic]
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import SCENES_DIR  # noqa: E402
from twin.campaigns.executors import local_executor  # noqa: E402
from twin.campaigns.studies import load_study, run_study  # noqa: E402


def _rows(folder: Path) -> list[tuple]:
    with open(folder / "trials.csv", newline="") as f:
        return [
            (
                r["number"],
                r["control.v7_m_s"],
                r["control.thresholds[0]"],
                r["system.q7.travel_m"],
                r["status"],
            )
            for r in csv.DictReader(f)
        ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--mode", choices=("kinematic", "dynamic"), default="kinematic")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "study.toml"
        path.write_text(
            f'name = "bench"\nscene = "{SCENES_DIR / "paper_sim.toml"}"\nmode = "{args.mode}"\n'
            f'sampler = "tpe"\ntrials = {args.trials}\nbatch = 8\nseed = 7\nkeep = "none"\n'
            '[[param]]\nkey = "control.v7_m_s"\nrange = [0.15, 0.5]\n'
            '[[param]]\nkey = "control.thresholds[0]"\nrange = [0.6, 0.9]\nstep = 0.05\n'
            '[[objective]]\nkey = "system.q7.travel_m"\n'
        )
        study = load_study(path)
        rate, rows = {}, {}
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            run_study(study, out, local_executor(workers))
            wall = time.perf_counter() - t0
            rate[workers] = 60.0 * args.trials / wall
            rows[workers] = _rows(out)
            print(
                f"  {workers} worker(s): {args.trials} {args.mode} trials in {wall:.1f} s, "
                f"{rate[workers]:.1f} trials/min",
                flush=True,
            )
    ratio = rate[2] / rate[1]
    same = rows[1] == rows[2]
    print(
        f"2 workers / 1: {ratio:.2f} (target >= 1.7: {'met' if ratio >= 1.7 else 'missed'}); "
        f"trials identical: {same}"
    )
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
