"""Lockstep against the controller emulator over UDP on 127.0.0.1: the robot and the twin
follow the same references; faults end the motion safely and the log keeps everything up
to them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.devices import Device
from hardware.melfa import MelfaLink
from hardware.melfa_emulator import MelfaEmulator
from scenes import movable_text
from twin.files.scene import load_scene
from twin.plants.devices import open_scene_robot, robot_emulation
from twin.plants.lockstep import LockstepPlant, StartError
from twin.plants.start import SETTLE_S, joint_move
from twin.runs.case import build_cycle, initial_config, run_case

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
    text = movable_text("rv2fb_demo.toml")
    text = text[: text.index("[path]")] + SHORT_PATH
    path = tmp_path_factory.mktemp("lockstep") / "short.toml"
    path.write_text(text)
    return load_scene(path)


def _run(scene, tmp_path, robot):
    plant = LockstepPlant(scene, robot)
    res, rows = run_system(scene, tmp_path, plant)
    return res, plant, rows


def test_fault_free_lockstep_completes_under_the_warning(scene, tmp_path):
    res, plant, rows = _run(scene, tmp_path, open_scene_robot(scene, "emulator"))
    assert res.completed and res.events == []
    assert plant.stop_reason is None and plant.warnings == 0
    assert plant.link.stats.lost == 0
    assert len(rows) == res.periods
    robot_q = np.array([[float(r[f"q{i}_robot_rad"]) for i in range(1, 7)] for r in rows])
    twin_q = np.array([[float(r[f"q{i}_act_rad"]) for i in range(1, 7)] for r in rows])
    assert np.abs(robot_q - twin_q).max() < plant.settings.warn_rad


def _fault_at(scene) -> int:
    """The packet a hundred periods into the path, from the scene: the start packet, the
    move from where the emulated arm stands to the path's start and the settling."""
    robot = scene.robot
    q_home = robot.joint_map.to_model(robot_emulation(scene).J_start_rad).tolist()
    cycle = build_cycle(scene, initial_config(scene), hold_q7=False)
    first = cycle.step(_first_sample(scene), scene.q7_start_m, scene.q7_start_m).q
    step = [v * scene.control.dt_s for v in robot.qd_max_rad_s]
    settle = math.ceil(SETTLE_S / scene.control.dt_s)
    move = list(joint_move(q_home, first, step, scene.lockstep.bring_speed_frac, settle))
    return 1 + len(move) + 100


def _first_sample(scene):
    from control.path import SplinePath

    path = SplinePath()
    path.append(scene.segments[0].waypoints)
    return path.sample(0.0)[0]


def _faulted_run(scene, tmp_path, **faults):
    """A lockstep run with the emulator's faults switched on a hundred periods into the
    path; also the safe-stop events it ended with, and the packet the faults began at."""
    robot = open_scene_robot(scene, "emulator")
    fault_at = _fault_at(scene)
    for name, value in faults.items():
        setattr(robot.emulator.faults, name, value)
    robot.emulator.faults.after_packets = fault_at
    res, plant, rows = _run(scene, tmp_path, robot)
    return res, plant, rows, [e for e in res.events if e.kind == "safe_stop"], fault_at


def test_a_stuck_joint_stops_the_motion_safely(scene, tmp_path):
    res, plant, rows, stops, fault_at = _faulted_run(scene, tmp_path, stuck_joint=0)
    assert stops and "diverge" in stops[0].detail and not res.completed
    assert plant.link.ended
    # Found within a bounded number of periods of the fault, and logged up to the stop.
    assert 0 < plant.link.stats.sent - fault_at <= 150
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
    res, plant, rows, stops, fault_at = _faulted_run(scene, tmp_path, offset_rad=offset)
    assert stops and "diverge" in stops[0].detail
    assert 0 < plant.link.stats.sent - fault_at <= 10  # a step fault is seen at once


def test_a_lost_link_stops_the_motion_safely(scene, tmp_path):
    res, plant, rows, stops, _ = _faulted_run(scene, tmp_path, drop_every=1)
    assert stops and "lost in a row" in stops[0].detail
    assert len(rows) == res.periods


def test_a_start_outside_the_limits_is_refused(scene):
    robot = scene.robot
    q_bad = [0.0, math.radians(-60.0), -1.0, 0.0, 0.5, 0.0]  # q2 below its -30 deg
    J_bad = robot.joint_map.to_controller(q_bad).tolist()
    with MelfaEmulator(J_bad, robot.J_min_rad, robot.J_max_rad, robot.qd_max_rad_s) as emu:
        link = MelfaLink(*emu.address, period_s=scene.control.dt_s)
        plant = LockstepPlant(scene, Device("melfa://127.0.0.1", link))
        try:
            with pytest.raises(StartError, match="q2 = -60.0 deg"):
                run_case(scene, "system", initial_config(scene), plant=plant)
        finally:
            plant.close()
