"""Tracking on the twin when its bodies are not what its controllers are told, against
the paper: ``twincell mismatch``'s campaign (twin/campaigns/mismatch/campaign.py) over N
draws for each controller, the exact model its yardstick in the same run, and the paper's figure
(paper_sim: D2 <= 0.65 mm); and whether the held case still fails as in the paper (one
draw).

Run: .venv/bin/python benchmarks/bench_mismatch.py [--scene scenes/paper_sim.toml]
     [--draws 20] [--controllers pid_dob,computed_torque] [--jobs 2]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import SCENES_DIR  # noqa: E402
from twin.campaigns.executors import local_executor  # noqa: E402
from twin.campaigns.mismatch.campaign import run_mismatch, scene_with_draw  # noqa: E402
from twin.case.loop import initial_config, run_case  # noqa: E402

PAPER_D2_MM = 0.65


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(SCENES_DIR / "paper_sim.toml"))
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--controllers", default="pid_dob,computed_torque")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    controllers = args.controllers.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        data = run_mismatch(
            Path(args.scene), args.draws, controllers, Path(tmp), local_executor(args.jobs)
        )
    print(f"scene {args.scene}: the system case, {args.draws} mismatch draws, {data['figure']}")
    for c, f in data["controllers"].items():
        print(
            f"  {c:16s} exact model {f['exact']:.3f} mm | mismatch: worst {f['worst']:.3f} mm "
            f"(seed {f['worst_seed']}), median {f['median']:.3f}, best {f['best']:.3f} | "
            f"worst / exact {f['worst'] / f['exact']:.2f}x, worst / paper's {PAPER_D2_MM} mm "
            f"{f['worst'] / PAPER_D2_MM:.2f}x"
            + (f" | not completed: seeds {f['not_completed']}" if f["not_completed"] else "")
        )
        scene = scene_with_draw(args.scene, c, 1)
        held = run_case(scene, "held", initial_config(scene)).summary()
        print(f"  {c:16s} held case (seed 1): completed {held['completed']}, "
              f"events {held['events_by_kind']}")  # fmt: skip
    print(f"{len(data['runs'])} runs, speed-up {data['speed_up']:.2f}x on {args.jobs} workers")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
