"""The lockstep loop's period with the camera worker running, against without it: the
default job's first part (scenes/rv2fb_cell.toml, the cover) in lockstep with the
emulated robot and conveyor board, once as the scene is (its picture due 0.3 s in,
rendered, seen and its path sampled in the worker process while the loop runs) and once
with the worker's path given to the loop before the start (the same motion, no worker).
Prints, for each, the period jitter (median, p99, max), late and missed periods, the
loop's work per period in CPU time, and the worker's time from picture to path.

Run: .venv/bin/python benchmarks/bench_camera_lockstep.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import movable_text  # noqa: E402
from twin.case.loop import initial_config, run_case  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.plants.devices import open_scene_conveyor, open_scene_robot  # noqa: E402
from twin.plants.kinematic import KinematicPlant  # noqa: E402
from twin.plants.lockstep import LockstepPlant  # noqa: E402


def _cover_text() -> str:
    """rv2fb_cell with the cover only (the L plate comes at 100 s)."""
    text = movable_text("rv2fb_cell.toml")
    text = text[: text.index("[[part]]\n# The production")] + text[text.index("[camera]") :]
    return text[: text.index("[[path.segment]]\narrive_s = 100.5")]


def _known_path_text(text: str, folder: Path) -> str:
    """The same job with the camera's path written into the scene from the start: the
    picture planned once, offline (a kinematic run), its segments as [[path.segment]]."""
    scene = load_scene(_write(folder / "camera.toml", text))
    res = run_case(scene, "system", initial_config(scene), plant=KinematicPlant(scene))
    (shot,) = res.captures
    rows = []
    for w in shot.segments:
        pts = ",\n".join(
            f'  {{ label = "{lab or "c"}", r_m = [{r[0]:.7f}, {r[1]:.7f}, {r[2]:.7f}], '
            f"a = [{a[0]:.7f}, {a[1]:.7f}, {a[2]:.7f}], b = [{b[0]:.7f}, {b[1]:.7f}, {b[2]:.7f}] }}"
            for r, a, b, lab in zip(w.r, w.a, w.b, list(w.label) + [""] * len(w.r), strict=False)
        )
        rows.append(f"[[path.segment]]\narrive_s = 0.0\npoints = [\n{pts},\n]\n")
    head, path = text[: text.index("[vision]")], text[text.index("[path]") :]
    first, rest = path.split("[[path.segment]]\narrive_s = 0.5", 1)
    return head + first + "".join(rows) + "[[path.segment]]\narrive_s = 0.0" + rest


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


class _For(LockstepPlant):
    """Ends the run (through the decelerating stop) after ``seconds``."""

    seconds = 20.0
    periods = 0

    def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
        super().actuate(q_ref, q7_ref_m, q7_vel_m_s)
        self.periods += 1
        if self.periods * self.scene.control.dt_s >= self.seconds:
            self._stop("the benchmark's end")


def _run(scene, seconds: float) -> dict:
    plant = _For(scene, open_scene_robot(scene, "emulator"), open_scene_conveyor(scene, "emulator"))
    plant.seconds = seconds
    try:
        res = run_case(scene, "system", initial_config(scene), plant=plant)
    finally:
        plant.close()
    starts = np.asarray(plant.clock.starts)
    jitter = np.abs(np.diff(starts) * 1e3 - scene.control.dt_s * 1e3)
    n = len(jitter)
    rep = plant.report()
    return {
        "periods": int(n),
        "stop": rep["stop_reason"],
        "median": float(np.median(jitter)),
        "p99": float(np.percentile(jitter, 99)),
        "max": float(jitter.max()),
        "late": rep["late_cycles"],
        "missed": rep["missed_periods"],
        "work": rep["work_cpu_ms"],
        "misses": rep["controller_miss_periods"],
        "stolen_ms": rep["stolen_ms"],
        "captures": [(c.time_s, c.path_at_s) for c in res.captures],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=20.0, help="each run's length after the start (20 s)"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        text = _cover_text()
        with_worker = load_scene(_write(folder / "camera.toml", text))
        without = load_scene(_write(folder / "known.toml", _known_path_text(text, folder)))
        out = {
            "camera worker": _run(with_worker, args.seconds),
            "path known": _run(without, args.seconds),
        }
    for name, r in out.items():
        print(
            f"{name:>13}: {r['periods']} periods, jitter median {r['median']:.3f} ms, p99 "
            f"{r['p99']:.3f} ms, max {r['max']:.3f} ms; late {r['late']}, missed {r['missed']}; "
            f"work CPU median {r['work']['median']:.2f} p99 {r['work']['p99']:.2f} max "
            f"{r['work']['max']:.2f} ms; controller misses {r['misses']}; stolen "
            f"{r['stolen_ms']} ms; stop: {r['stop']}"
        )
        for t, at in r["captures"]:
            print(f"{'':>15}picture at {t:.3f} s, its path joined at {at:.3f} s")
    a, b = out["camera worker"], out["path known"]
    print(
        f"ratio camera worker / path known: p99 {a['p99'] / b['p99']:.2f}, "
        f"max {a['max'] / b['max']:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
