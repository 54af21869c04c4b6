"""Lockstep against the controller emulator over UDP on 127.0.0.1: the robot and the twin
follow the same references; faults end the motion safely and the log keeps everything up
to them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.melfa import MelfaLink
from hardware.melfa_emulator import MelfaEmulator
from scenes import SCENES_DIR
from twin.kinematic import initial_config, run_case
from twin.lockstep import LockstepPlant, StartError, emulator_for
from twin.scene import load_scene

from .lockstepruns import run_system

SHORT_PATH = """[path]
[[path.segment]]
arrive_s = 0.0
points = [
  { label = "1", r_m = [-0.03, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
  { label = "2", r_m = [0.03, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
]
"""


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    text = (SCENES_DIR / "rv2fb_demo.toml").read_text()
    text = text.replace('robot = "robots/', f'robot = "{SCENES_DIR}/robots/')
    text = text[: text.index("[path]")] + SHORT_PATH
    path = tmp_path_factory.mktemp("lockstep") / "short.toml"
    path.write_text(text)
    return load_scene(path)


def _run(scene, tmp_path, emulator):
    link = MelfaLink(*emulator.address, period_s=scene.control.dt_s)
    plant = LockstepPlant(scene, link, emulator=emulator)
    res, rows = run_system(scene, tmp_path, plant)
    return res, plant, rows


def test_fault_free_lockstep_completes_under_the_warning(scene, tmp_path):
    res, plant, rows = _run(scene, tmp_path, emulator_for(scene))
    assert res.completed and res.events == []
    assert plant.stop_reason is None and plant.warnings == 0
    assert plant.link.stats.lost == 0
    assert len(rows) == res.periods
    robot_q = np.array([[float(r[f"q{i}_robot_rad"]) for i in range(1, 7)] for r in rows])
    twin_q = np.array([[float(r[f"q{i}_act_rad"]) for i in range(1, 7)] for r in rows])
    assert np.abs(robot_q - twin_q).max() < plant.settings.warn_rad


# The move to the start and the settling take about 390 packets, the path 354 more: a
# fault from packet 500 on comes a hundred periods into the path.
FAULT_AT = 500


def _faulted_run(scene, tmp_path, **faults):
    """A lockstep run with the emulator's faults switched on from FAULT_AT; also the
    safe-stop events it ended with."""
    emulator = emulator_for(scene)
    for name, value in faults.items():
        setattr(emulator.faults, name, value)
    emulator.faults.after_packets = FAULT_AT
    res, plant, rows = _run(scene, tmp_path, emulator)
    return res, plant, rows, [e for e in res.events if e.kind == "safe_stop"]


def test_a_stuck_joint_stops_the_motion_safely(scene, tmp_path):
    res, plant, rows, stops = _faulted_run(scene, tmp_path, stuck_joint=0)
    assert stops and "diverge" in stops[0].detail and not res.completed
    assert plant.link.ended
    # Found within a bounded number of periods of the fault, and logged up to the stop.
    assert plant.link.stats.sent - FAULT_AT <= 150
    assert len(rows) == res.periods and float(rows[-1]["div_rad"]) > plant.settings.warn_rad


def test_the_report_shows_the_divergence(scene, tmp_path):
    import json

    from twin.cli import main

    out = tmp_path / "run"
    argv = ["run", str(scene.path), "--robot", "emulator", "--held", "-o", str(out)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "lockstep" in summary["cases"]["system"] and "lockstep" not in summary["cases"]["held"]
    assert (out / "report_divergence.png").stat().st_size > 10_000
    assert "report_divergence.png" in (out / "report.html").read_text()


def test_a_feedback_offset_stops_the_motion_safely(scene, tmp_path):
    offset = [0.0, 0.0, 0.0, 0.05, 0.0, 0.0]  # a bad calibration of J4
    res, plant, rows, stops = _faulted_run(scene, tmp_path, offset_rad=offset)
    assert stops and "diverge" in stops[0].detail
    assert plant.link.stats.sent - FAULT_AT <= 10  # a step fault is seen at once


def test_a_lost_link_stops_the_motion_safely(scene, tmp_path):
    res, plant, rows, stops = _faulted_run(scene, tmp_path, drop_every=1)
    assert stops and "lost in a row" in stops[0].detail
    assert len(rows) == res.periods


def test_a_start_outside_the_limits_is_refused(scene):
    robot = scene.robot
    q_bad = [0.0, math.radians(-60.0), -1.0, 0.0, 0.5, 0.0]  # q2 below its -30 deg
    J_bad = robot.joint_map.to_controller(q_bad).tolist()
    with MelfaEmulator(J_bad, robot.J_min_rad, robot.J_max_rad, robot.qd_max_rad_s) as emu:
        link = MelfaLink(*emu.address, period_s=scene.control.dt_s)
        plant = LockstepPlant(scene, link)
        try:
            with pytest.raises(StartError, match="q2 = -60.0 deg"):
                run_case(scene, "system", initial_config(scene), plant=plant)
        finally:
            plant.close()
