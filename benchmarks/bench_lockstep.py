"""Loop timing of the whole lockstep: the control cycle, the twin (seven physics steps per
period) and the MXT exchange with the controller emulator, each 7.1 ms period held on
the monotonic clock, for about a minute (the rv2fb_demo rectangle drawn again and
again). Prints the period jitter, late and missed cycles, and the work per period
against the period.

Run: .venv/bin/python benchmarks/bench_lockstep.py [--laps 6]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import movable_text  # noqa: E402
from twin.case.loop import initial_config, run_case  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.plants.devices import open_scene_robot  # noqa: E402
from twin.plants.lockstep import LockstepPlant  # noqa: E402

CORNERS = [(-0.03, 0.33), (0.03, 0.33), (0.03, 0.37), (-0.03, 0.37)]


def _scene(laps: int, folder: Path):
    text = movable_text("rv2fb_demo.toml")
    points = []
    for lap in range(laps):
        for k, (x, y) in enumerate(CORNERS):
            # a hair's shift per lap keeps consecutive waypoints apart
            points.append((f"{lap}.{k + 1}", x, y + 1e-4 * lap))
    rows = ",\n".join(
        f'  {{ label = "{lab}", r_m = [{x}, {y}, 0.10], a = [0.0, 0.0, -1.0], '
        f"b = [1.0, 0.0, 0.0] }}"
        for lab, x, y in points
    )
    text = text[: text.index("[path]")] + (
        f"[path]\n[[path.segment]]\narrive_s = 0.0\npoints = [\n{rows},\n]\n"
    )
    path = folder / "laps.toml"
    path.write_text(text)
    return load_scene(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laps", type=int, default=6, help="rectangles drawn (6: about 60 s)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scene = _scene(args.laps, Path(tmp))
        plant = LockstepPlant(scene, open_scene_robot(scene, "emulator"))
        t0 = time.perf_counter()
        try:
            res = run_case(scene, "system", initial_config(scene), plant=plant)
        finally:
            plant.close()
        wall = time.perf_counter() - t0
    period_ms = scene.control.dt_s * 1000.0
    periods = np.diff(plant.clock.starts) * 1000.0
    jitter = np.abs(periods - period_ms)
    report = plant.report()
    print(
        f"lockstep on {scene.name} x{args.laps}: {len(periods)} periods of {period_ms:.1f} ms "
        f"({wall:.0f} s wall), completed {res.completed}, stop {report['stop_reason']}"
    )
    print(
        f"period jitter: median {np.median(jitter):.3f} ms, p99 {np.percentile(jitter, 99):.3f} "
        f"ms, max {jitter.max():.3f} ms; late cycles {len(plant.clock.late)}, missed periods "
        f"{plant.clock.missed}"
    )
    busy = wall / len(periods) * 1000.0
    print(f"wall per period {busy:.2f} ms against its {period_ms:.1f} ms (the rest is waiting)")
    work = report["work_cpu_ms"]
    print(
        f"the loop's work per period (its thread's CPU time): median {work['median']:.3f} ms, "
        f"p99 {work['p99']:.3f} ms, max {work['max']:.3f} ms; ratio p99 / period "
        f"{work['p99'] / period_ms:.2f}"
    )
    print(
        f"robot against twin: largest joint difference {report['max_joint_diff_rad']:.5f} rad, "
        f"TCP {report['max_tcp_diff_mm']:.3f} mm, warnings {report['warning_periods']}"
    )
    print(f"packets: {report['packets']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
