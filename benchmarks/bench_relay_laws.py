"""The relay's laws side by side on the default job: how often each reverses the belt,
how far it moves it, how near the indicators come to their thresholds, and how well the
tool follows the parts (D_part), against the paper's relay measured in the same run.

Each candidate is the default job (scenes/rv2fb_cell.toml) with its [control] relay
settings (:class:`control.relay.Relay`): the dwell between reversals, the hysteresis on
the direction, the velocity's acceleration limit, the speed falling with the margin's
slope. The paper's relay (no dwell, a step to v7 in a period) is more than the belt's
drive file allows, so it runs on a copy of that file without its limits (the twin alone
only: no board would take it). ``--lockstep`` runs the candidates the drive allows
synchronized with the emulated robot and conveyor too (about 3 minutes each); ``--q7
planned`` adds the planned q7's case.

Each run is deterministic (the twin alone), so one run a candidate is its figure;
``--repeat`` runs each again and prints the median of its wall time beside the ratio of
its reversals and D_part to the paper's relay.

Run: .venv/bin/python benchmarks/bench_relay_laws.py [--lockstep] [--planned]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "rv2fb_cell.toml"
DRIVE = ROOT / "scenes" / "drives" / "conveyor_belt.toml"

PAPER = "paper"
CANDIDATES: dict[str, dict[str, float]] = {
    # name: the [control] keys it sets (the rest the default job's)
    PAPER: {"reversal_dwell_s": 0.0, "relay_accel_m_s2": 0.0},
    "dwell 1 s": {"reversal_dwell_s": 1.0, "relay_accel_m_s2": 0.175},
    "dwell 1.5 s": {"reversal_dwell_s": 1.5, "relay_accel_m_s2": 0.175},
    "dwell 1 s, hysteresis 0.0005": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.175,
        "direction_hysteresis": 0.0005,
    },
    "dwell 1 s, slope 0.0005": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.175,
        "relay_slope_full": 0.0005,
    },
    "dwell 1.2 s": {"reversal_dwell_s": 1.2, "relay_accel_m_s2": 0.175},
    "dwell 1 s, slope 0.0002": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.175,
        "relay_slope_full": 0.0002,
    },
    "dwell 1 s, slope 0.001": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.175,
        "relay_slope_full": 0.001,
    },
    "dwell 1 s, accel 0.1": {"reversal_dwell_s": 1.0, "relay_accel_m_s2": 0.1},
    "dwell 1 s, slope 0.0003": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.175,
        "relay_slope_full": 0.0003,
    },
    "dwell 1 s, slope 0.0005, accel 0.1": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.1,
        "relay_slope_full": 0.0005,
    },
    "dwell 1 s, slope 0.002": {
        "reversal_dwell_s": 1.0,
        "relay_accel_m_s2": 0.175,
        "relay_slope_full": 0.002,
    },
}


def _variant(tmp: Path, name: str, keys: dict[str, float]) -> Path:
    """The default job with ``keys`` in its [control] (the paper's on a drive file
    without the motor's limits)."""
    lines = [f'base = "{SCENE}"', f'name = "rv2fb_cell {name}"', "[control]"]
    lines += [f"{k} = {v!r}" for k, v in keys.items()]
    if name == PAPER:
        drive = tmp / "belt_without_limits.toml"
        text = DRIVE.read_text()
        text = text.replace("reversal_min_s = 1.0", "reversal_min_s = 0.0")
        text = text.replace("accel_max_m_s2 = 0.25", "accel_max_m_s2 = 100.0")
        drive.write_text(text)
        lines += ["[drives]", f'q7_drive = "{drive}"']
    path = tmp / f"{name.replace(' ', '_').replace(',', '')}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(scene: Path, out: Path, lockstep: bool, planned: bool) -> tuple[dict, float]:
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(scene), "-o", str(out)]
    cmd += ["--q7", "both" if planned else "relay"]
    if lockstep:
        cmd += ["--robot", "emulator", "--conveyor", "emulator"]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    summary = out / "summary.json"
    if not summary.is_file():
        raise SystemExit(f"{scene.name}: no summary ({done.returncode}):\n{done.stderr[-2000:]}")
    return json.loads(summary.read_text()), wall


def _row(case: dict) -> dict:
    q7 = case["q7"]
    parts = {c["part"]: c for c in case.get("contours", [])}

    def part(i: int, key: str) -> float | None:
        return parts.get(i, {}).get(key)

    return {
        "reversals": q7["reversals"],
        "gap": q7["reversal_gap_min_s"],
        "travel": q7["travel_m"],
        "margin": q7["worst_margin"],
        "events": sum(len(v) for v in case["events_by_kind"].values()),
        "kinds": ",".join(case["events_by_kind"]) or "-",
        "cover": (part(1, "D_part_max_mm"), part(1, "D_part_p95_mm")),
        "lplate": (part(2, "D_part_max_mm"), part(2, "D_part_p95_mm")),
        "cover_robot": part(1, "D_part_robot_max_mm"),
        "lplate_robot": part(2, "D_part_robot_max_mm"),
        "completed": case["completed"],
    }


def _fmt(x, spec: str = ".3f") -> str:
    return "-" if x is None else format(x, spec)


def _print(rows: list[tuple[str, str, dict, float]], yard: dict) -> None:
    head = (
        "| law | run | case | reversals (x paper) | shortest gap [s] | q7 travel [m] | worst m | "
        "events | D_part cover max / p95 [mm] | L plate max / p95 [mm] | robot's feedback "
        "cover / L plate [mm] | wall median [s] |"
    )
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for name, run, case_name, r, wall in rows:
        ratio = r["reversals"] / yard["reversals"] if yard["reversals"] else float("nan")
        print(
            f"| {name} | {run} | {case_name} | {r['reversals']} ({ratio:.2f}) | {_fmt(r['gap'])} | "
            f"{r['travel']:.3f} | {r['margin']:+.3f} | {r['events']} {r['kinds']} | "
            f"{_fmt(r['cover'][0])} / {_fmt(r['cover'][1])} | "
            f"{_fmt(r['lplate'][0])} / {_fmt(r['lplate'][1])} | "
            f"{_fmt(r['cover_robot'])} / {_fmt(r['lplate_robot'])} | {wall:.1f} |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lockstep", action="store_true", help="also synchronized, both emulators")
    ap.add_argument("--planned", action="store_true", help="the planned q7's case too")
    ap.add_argument("--repeat", type=int, default=1, help="runs per candidate (wall median)")
    ap.add_argument("--only", nargs="*", help="candidates by name (default: all)")
    args = ap.parse_args()
    names = args.only or list(CANDIDATES)
    if PAPER not in names:
        names.insert(0, PAPER)
    rows = []
    yard: dict | None = None
    with tempfile.TemporaryDirectory() as tmp_:
        tmp = Path(tmp_)
        for name in names:
            scene = _variant(tmp, name, CANDIDATES[name])
            runs = [("twin alone", False)]
            if args.lockstep and name != PAPER:
                runs.append(("lockstep", True))
            for run, lockstep in runs:
                walls = []
                for k in range(args.repeat if not lockstep else 1):
                    out = tmp / f"{scene.stem}_{run.replace(' ', '_')}_{k}"
                    summary, wall = _run(scene, out, lockstep, args.planned)
                    walls.append(wall)
                for case_name in ("system", "planned"):
                    if case_name not in summary["cases"]:
                        continue
                    r = _row(summary["cases"][case_name])
                    if yard is None:
                        yard = r
                    rows.append((name, run, case_name, r, statistics.median(walls)))
                print(f"  {name}, {run}: done in {statistics.median(walls):.1f} s", flush=True)
    _print(rows, yard)


if __name__ == "__main__":
    main()
