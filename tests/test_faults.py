"""The fault campaign (``twincell faults``), short: four fault classes on the contour of
rv2fb_demo, in lockstep with the emulated robot (UDP on 127.0.0.1) and the conveyor's
firmware on the emulated board (a pty)."""

from __future__ import annotations

import json
import re

import pytest

from hardware.realtime import stolen_s
from scenes import SCENES_DIR
from twin.cli import main

from .machine import STOLEN_SKIP_S


def _table(data: dict) -> list[tuple]:
    """The campaign's table: each fault and point, caught or not, and what stopped it (its
    figures left out; a burst the controller may or may not miss cycles for, its end)."""
    return [
        (r["fault"], r["point"], r["caught"],
         None if r["fault"] == "lost_burst_10" else re.sub(r"[-+]?\d[\d.]*", "#", r["detail"]))
        for r in data["runs"]
    ]  # fmt: skip


def _campaign(out, *more: str) -> tuple[int, dict, float]:
    before = stolen_s()
    scene = str(SCENES_DIR / "rv2fb_demo.toml")
    code = main(["faults", scene, "--short", "-o", str(out), *more])
    return code, json.loads((out / "faults.json").read_text()), stolen_s() - before


def test_the_short_campaign_catches_every_fault_and_stops_within_the_limits(tmp_path, capsys):
    # one run at a time, then two at once (a core each): the same table
    code, data, stolen = _campaign(tmp_path / "faults", "--workers", "1")
    code2, data2, stolen2 = _campaign(tmp_path / "faults2", "--workers", "2")
    stolen += stolen2
    text = capsys.readouterr().out
    runs = {r["fault"]: r for r in data["runs"]}
    # a fault never injected because every attempt's run ended first (the controller's
    # misses), while the hypervisor stole seconds: the machine's, not the code's (see
    # tests/machine.py); a fault injected and not caught still fails
    never = [r["fault"] for r in data["runs"] + data2["runs"] if not r["injected"]]
    if never and stolen >= STOLEN_SKIP_S * 2 * len(data["runs"]):
        pytest.skip(
            f"the hypervisor stole {stolen * 1e3:.0f} ms over the campaigns, whose runs "
            f"ended before injecting {', '.join(never)}: "
            + "; ".join(
                r["detail"][:120] for r in data["runs"] + data2["runs"] if not r["injected"]
            )
        )
    assert data["finished"] and set(runs) == {
        "lost_burst_10",
        "stuck_joint",
        "board_unplugged",
        "sigterm",
    }
    assert code == 0 and code2 == 0, text
    assert data2["finished"] and _table(data2) == _table(data)
    assert "2 run(s) at once" in text and "speed-up" in text
    for name, r in runs.items():
        assert r["caught"] and r["rows_on_disk"], (name, r)
        assert r["point"] == "contour"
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
