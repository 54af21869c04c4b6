"""The fault campaign's page (``faults.html``): one line per fault and injection point,
caught or not, and what the stop was like."""

from __future__ import annotations

import html
import json
from pathlib import Path

from control.errors import TwincellError

__all__ = ["faults_page"]

_HEAD = (
    "fault",
    "point (period)",
    "caught",
    "periods to the stop",
    "stop: periods, peak speed / acceleration of their limits",
    "robot travel after the fault [mm]",
    "belt travel after the fault [mm]",
    "every row on disk",
    "what happened",
)


def _row(run: dict) -> str:
    stop = run.get("stop") or {}
    stop_text = (
        f"{stop.get('periods')}, {stop.get('peak_speed_ratio')} / {stop.get('peak_accel_ratio')}"
        if stop
        else "-"
    )
    cells = (
        run["fault"],
        f"{run['point']} ({run['period']})",
        "yes" if run["caught"] else "NO",
        "-" if run["periods_to_stop"] is None else run["periods_to_stop"],
        stop_text,
        "-" if run["robot_travel_mm"] is None else run["robot_travel_mm"],
        "-" if run["belt_travel_mm"] is None else run["belt_travel_mm"],
        "yes" if run["rows_on_disk"] else "NO",
        (run["detail"] or ("completed" if run["completed"] else ""))
        + "".join(
            f" [run again: an earlier attempt ended first: {e}]" for e in run.get("pre_empted", [])
        ),
    )
    colour = "" if run["caught"] else ' style="background:#fdd"'
    return f"<tr{colour}>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>"


def faults_page(folder: Path) -> Path:
    """Write ``faults.html`` from the folder's ``faults.json``; returns its path."""
    folder = Path(folder)
    path = folder / "faults.json"
    if not path.is_file():
        raise TwincellError(f"{folder}: no faults.json (not a fault campaign's folder)")
    data = json.loads(path.read_text(encoding="utf-8"))
    runs = data["runs"]
    caught = sum(r["caught"] for r in runs)
    points = ", ".join(
        f"{k} at {v['time_s']} s (period {v['period']})" for k, v in data["points"].items()
    )
    head = "".join(f"<th>{h}</th>" for h in _HEAD)
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>twincell fault campaign</title>
<style>body {{ font-family: sans-serif; max-width: 1250px; margin: 2em auto; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 4px 8px; }}
</style></head><body>
<h1>Fault campaign: {caught} of {len(runs)} caught</h1>
<p>Scene <code>{html.escape(str(data["scene"]))}</code>, in lockstep with the emulated robot
and conveyor; injection points: {html.escape(points)}.
{"" if data.get("finished") else "<b>Interrupted: the runs done so far.</b>"}</p>
<table><tr>{head}</tr>
{"".join(_row(r) for r in runs)}</table>
<p>What this campaign cannot show, for the real cell to test by hand: the emergency stop
chain (the robot controller's and the motor's power), the brakes, the drives' own
limits, and the wiring (docs/hardware.md).</p>
</body></html>
"""
    out = folder / "faults.html"
    out.write_text(page, encoding="utf-8")
    return out
