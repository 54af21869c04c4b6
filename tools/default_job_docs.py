#!/usr/bin/env python3
"""``make docs``: the default job run, and every figure the README and docs give of it
written from that run (never typed by hand): the twin alone (``runs/default``, as
``make run`` makes it) and synchronized with the emulated robot and conveyor
(``runs/default-synchronized``). It rewrites the blocks between ``<!-- generated:NAME -->``
and ``<!-- /generated:NAME -->`` in README.md and docs/*.md, and copies the report's
first figure and a camera picture into docs/images/.

    python tools/default_job_docs.py [--no-synchronized] [--reuse]

``--reuse``: the run folders already there are read, not run again. Blocks:
``default-job-output`` (the twin alone's lines, as printed), ``synchronized-output``
(the synchronized run's), ``default-job-figures`` (a table of both)."""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = "scenes/rv2fb_cell.toml"
ALONE = Path("runs/default")
SYNCED = Path("runs/default-synchronized")
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def run(folder: Path, extra: list[str]) -> list[str]:
    """``twincell run`` of the default job into ``folder``; the lines it printed (the
    real-time factor's left out: it is the machine's, not the job's)."""
    shutil.rmtree(ROOT / folder, ignore_errors=True)
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", SCENE, "-o", str(folder), *extra]
    cmd += ["--parts-db", str(folder / "parts.sqlite")]
    print("$", " ".join(cmd[2:]), flush=True)
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"the default job failed (exit {p.returncode}):\n{p.stdout}\n{p.stderr}")
    lines = [ln for ln in p.stdout.splitlines() if "real-time factor" not in ln]
    (ROOT / folder / "printed.txt").write_text("\n".join(lines) + "\n")
    return lines


def printed(folder: Path) -> list[str]:
    return (ROOT / folder / "printed.txt").read_text().splitlines()


def figures(alone: dict, synced: dict | None) -> list[str]:
    """A table of the default job's figures, from the runs' summaries."""
    rows = [
        "| run | case | ended | D_part max per part [mm] (the twin's) | D_drawing max per "
        "part [mm] (a real cell's: from the robot's feedback in lockstep) | q7 reversals | "
        "shortest gap [s] |"
    ]
    rows.append("|---|---|---|---|---|---|---|")
    for name, summary in (("twin alone", alone), ("synchronized", synced)):
        if summary is None:
            continue
        for case, s in summary["cases"].items():
            parts = ", ".join(
                f"{c['D_part_max_mm']:.3f}"
                for c in s.get("contours", [])
                if c.get("D_part_max_mm") is not None
            )
            drawing = ", ".join(
                f"{d:.3f}"
                for c in s.get("contours", [])
                if (d := c.get("D_drawing_robot_max_mm") or c.get("D_drawing_max_mm")) is not None
            )
            q = s.get("q7") or {}
            gap = q.get("reversal_gap_min_s")
            ended = "completed" if s["completed"] else f"stopped ({s['end']['reason']})"
            rows.append(
                f"| {name} | {case} | {ended} | {parts or '-'} | {drawing or '-'} | "
                f"{q.get('reversals', 0)} | "
                f"{'-' if gap is None else f'{gap:.3f}'} |"
            )
    return rows


def replace_block(text: str, name: str, body: list[str], fence: bool) -> str:
    """``text`` with its block ``name``'s body replaced (left as is where it has none)."""
    inner = ["```text", *body, "```"] if fence else body
    pattern = re.compile(
        rf"(<!-- generated:{name} -->\n).*?(<!-- /generated:{name} -->)", re.DOTALL
    )
    return pattern.sub(lambda m: m.group(1) + "\n".join(inner) + "\n" + m.group(2), text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--no-synchronized",
        action="store_true",
        help="run the twin alone only (the table keeps the last synchronized run's rows)",
    )
    ap.add_argument("--reuse", action="store_true", help="read the run folders already there")
    args = ap.parse_args()
    alone_lines = printed(ALONE) if args.reuse else run(ALONE, [])
    synced_lines = None
    if not args.no_synchronized:
        extra = ["--robot", "emulator", "--conveyor", "emulator"]
        synced_lines = printed(SYNCED) if args.reuse else run(SYNCED, extra)
    alone = json.loads((ROOT / ALONE / "summary.json").read_text())
    # (without a synchronized run this time, the table keeps the last one's, if any)
    synced_file = ROOT / SYNCED / "summary.json"
    synced = json.loads(synced_file.read_text()) if synced_file.is_file() else None
    blocks = {
        "default-job-output": (alone_lines, True),
        "default-job-figures": (figures(alone, synced), False),
    }
    if synced_lines is not None:
        blocks["synchronized-output"] = (synced_lines, True)
    for path in FILES:
        text = path.read_text()
        new = text
        for name, (body, fence) in blocks.items():
            new = replace_block(new, name, body, fence)
        if new != text:
            path.write_text(new)
            print(f"wrote {path.relative_to(ROOT)}")
    images = ROOT / "docs" / "images"
    images.mkdir(exist_ok=True)
    for src, dst in (
        ("report_contour_part1.png", "default_job_contour_part1.png"),
        ("system_part1_camera.png", "default_job_part1_camera.png"),
    ):
        shutil.copyfile(ROOT / ALONE / src, images / dst)
        print(f"wrote docs/images/{dst}")


if __name__ == "__main__":
    main()
