"""What recording a run as MCAP costs the twin, and how big the recording is: the default
job as `twincell run` runs it (held and system side by side on two cores, the dynamic
twin), with its recordings (the default) and with --no-mcap, alternated in the same run;
the real-time factor's median of each and their ratio, and the recordings' size against
the CSVs'.

Run: .venv/bin/python benchmarks/bench_recording.py [--scene scenes/rv2fb_cell.toml]
     [--repeat 3] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(scene: str, folder: Path, record: bool, jobs: int) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "twin.cli.launch",
        "run",
        scene,
        "-o",
        str(folder),
        "-j",
        str(jobs),
    ]
    if not record:
        cmd.append("--no-mcap")
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return json.loads((folder / "summary.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "rv2fb_cell.toml"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2, help="twincell run's -j (default 2)")
    args = ap.parse_args()
    rtf: dict[bool, list[float]] = {False: [], True: []}
    sizes = None
    for i in range(args.repeat):
        for record in (False, True) if i % 2 == 0 else (True, False):
            with tempfile.TemporaryDirectory() as tmp:
                folder = Path(tmp) / "run"
                summary = _run(args.scene, folder, record, args.jobs)
                rtf[record].append(summary["real_time_factor"])
                if record:
                    cases = summary["cases"]
                    csv = sum((folder / f"{c}.csv").stat().st_size for c in cases)
                    mcap = sum(c["recording"]["size_bytes"] for c in cases.values())
                    dropped = sum(c["recording"]["dropped"] for c in cases.values())
                    every = next(iter(cases.values()))["recording"]["every_periods"]
                    sizes = (csv, mcap, dropped, every)
            what = "with the recordings" if record else "--no-mcap"
            print(f"  repeat {i + 1}: {what}, real-time factor {rtf[record][-1]:.2f}", flush=True)
    plain, with_rec = statistics.median(rtf[False]), statistics.median(rtf[True])
    csv, mcap, dropped, every = sizes
    print(f"{Path(args.scene).name}, twincell run -j {args.jobs}, recording every {every} periods")
    print(
        f"  real-time factor, median of {args.repeat}: --no-mcap {plain:.2f}, with the "
        f"recordings {with_rec:.2f}: ratio {with_rec / plain:.3f} "
        f"(cost {100 * (1 - with_rec / plain):.1f} %)"
    )
    print(
        f"  size: CSVs {csv / 1e6:.2f} MB, recordings {mcap / 1e6:.2f} MB: ratio "
        f"{mcap / csv:.3f}; items dropped {dropped}"
    )


if __name__ == "__main__":
    main()
