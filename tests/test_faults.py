"""The fault campaign (``twincell faults``), short: four fault classes on the contour of
rv2fb_demo, in lockstep with the emulated robot (UDP on 127.0.0.1) and the conveyor's
firmware on the emulated board (a pty)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from scenes import SCENES_DIR
from twin.campaigns.faults.campaign import RUN_CORES, realtime_workers
from twin.cli import main

from .lockstepruns import MACHINE_CAUSES
from .machine import STEAL_SHARE, MachineWindow

ROOT = SCENES_DIR.parent

# What each fault of the short campaign is caught by, in the campaign's order (what one
# run at a time gives: the table must not depend on how many ran at once).
CAUGHT_BY = {
    "lost_burst_10": None,  # the controller may or may not miss cycles for it: its end varies
    "stuck_joint": "the robot's feedback of q",
    "board_unplugged": "the conveyor: the conveyor's port failed",
    "sigterm": "SignalStopError: terminated (SIGTERM)",
}


def _campaign(out, *more: str) -> tuple[int, dict, MachineWindow]:
    scene = str(SCENES_DIR / "rv2fb_demo.toml")
    with MachineWindow() as window:
        code = main(["faults", scene, "--short", "-o", str(out), *more])
    return code, json.loads((out / "faults.json").read_text()), window


def test_the_short_campaign_catches_every_fault_and_stops_within_the_limits(tmp_path, capsys):
    # two asked for: as many at once as the machine has room for (one per two cores)
    code, data, window = _campaign(tmp_path / "faults", "--workers", "2")
    text = capsys.readouterr().out
    runs = {r["fault"]: r for r in data["runs"]}
    # a fault never injected because every attempt's run ended first: skipped only where
    # the machine's timing is shown to be the cause (the controller's misses all of
    # commands sent late or slowed by the processor, none of our loop overrunning, and
    # the machine away a meaningful share of the campaign's time, the hypervisor's steal
    # or the stall witness's stalls: tests/machine.py); else it fails
    never = [r for r in data["runs"] if not r["injected"]]
    if never:
        causes = set().union(*(set(r["link"].get("controller_miss_periods") or {}) for r in never))
        away = window.away >= STEAL_SHARE * window.wall
        machine = bool(causes) and causes <= MACHINE_CAUSES and away
        said = (
            f"runs ended before injecting {', '.join(r['fault'] for r in never)} (misses by "
            f"{sorted(causes)}; {window.said()}): " + "; ".join(r["detail"][:120] for r in never)
        )
        if not machine:
            pytest.fail(said)
        pytest.skip(said)
    assert data["finished"] and [r["fault"] for r in data["runs"]] == list(CAUGHT_BY)
    assert code == 0, text
    for r in data["runs"]:
        cause = CAUGHT_BY[r["fault"]]
        assert r["caught"] and r["point"] == "contour", (r["fault"], r)
        assert cause is None or r["detail"].startswith(cause), (r["fault"], r["detail"])
    workers, why = realtime_workers(2)
    assert f"{workers} run(s) at once: {why}" in text and "speed-up" in text
    for name, r in runs.items():
        assert r["rows_on_disk"], (name, r)
    # a burst of ten lost replies is counted; the run goes on, or (the controller having
    # gone without commands while the link waited) stops safely
    assert runs["lost_burst_10"]["link"]["lost"] >= 10
    for name in ("stuck_joint", "board_unplugged", "sigterm"):
        r = runs[name]
        assert not r["completed"] and r["periods_to_stop"] is not None, (name, r)
        assert r["stop"]["peak_accel_ratio"] <= 1.0 + 1e-9, (name, r)
        # the robot goes on along the path until the stop, then stops within a few mm
        path_mm = 25.0 * (r["periods_to_stop"] + r["stop"]["periods"] + 4) * 0.0071
        assert r["robot_travel_mm"] is not None, (name, r)
        assert r["robot_travel_mm"] <= path_mm + 2.0, (name, r)
    assert runs["stuck_joint"]["periods_to_stop"] <= 150
    assert runs["board_unplugged"]["belt_travel_mm"] is not None
    page = (tmp_path / "faults" / "faults.html").read_text()
    assert "4 of 4 caught" in page and "emergency stop" in page


def test_runs_at_once_are_one_a_core_and_one_where_real_time_is_refused():
    from hardware.realtime import realtime_refused

    cores = len(os.sched_getaffinity(0))
    if realtime_refused() is None:
        most = max(1, cores // RUN_CORES)
        assert realtime_workers(cores + 1)[0] == most
        assert "one per 2 cores" in realtime_workers(cores + 1)[1]
        assert realtime_workers(None)[0] == most
    else:  # (this process itself may not: one at a time, said why)
        assert realtime_workers(cores + 1)[0] == 1
    if shutil.which("setpriv") is None:
        pytest.skip("no setpriv to take CAP_SYS_NICE away")
    # the same question asked by a process that may not use SCHED_FIFO (the capability
    # dropped from its bounding set before its exec)
    probe = (
        "from hardware.realtime import realtime_refused\n"
        "from twin.campaigns.faults.campaign import realtime_workers as w\n"
        "print(realtime_refused())\nprint(w(2)[0], w(None)[0])\nprint(w(2)[1])"
    )
    out = subprocess.run(
        ["setpriv", "--bounding-set=-sys_nice", sys.executable, "-c", probe],
        capture_output=True, text=True, timeout=60, check=True, cwd=ROOT,
    ).stdout.splitlines()  # fmt: skip
    if out[0] == "None":
        pytest.skip("this process's SCHED_FIFO did not need CAP_SYS_NICE (RLIMIT_RTPRIO)")
    assert out[1] == "1 1", out
    assert "real time is refused here (SCHED_FIFO" in out[2], out
