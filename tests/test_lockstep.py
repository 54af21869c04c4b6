"""Lockstep against the controller emulator over UDP on 127.0.0.1: the robot and the twin
follow the same references; faults end the motion safely and the log keeps everything up
to them."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from hardware.devices import Device
from hardware.melfa import MelfaLink
from hardware.melfa_emulator import MelfaEmulator
from scenes import movable_text
from twin.case.loop import build_cycle, case_result_of, initial_config, run_case
from twin.files.scene import load_scene
from twin.plants.devices import open_scene_robot, robot_emulation
from twin.plants.lockstep import LockstepPlant, StartError
from twin.plants.start import SETTLE_S, joint_move

from .lockstepruns import assert_nothing_of_ours, assert_ran_to_its_end, run_system
from .machine import real_time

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


def _assert_lost_are_dropped(plant) -> None:
    """Every reply the emulator dropped is a lost period, and so is at most one period
    for each reply that came late (a stall of the machine's: a reply taken in the next
    period's wait leaves its own period without one); every reply sent arrived."""
    st, emu = plant.link.stats, plant.robot.emulator
    assert emu.dropped <= st.lost <= emu.dropped + st.late, st
    assert st.replies == emu.replied, st


def _fault_free_run(scene, tmp_path):
    """Against a controller that counts as the manual says (its CCount from an arbitrary
    start, never an echo): the run completes with nothing of ours to show (see
    :func:`assert_nothing_of_ours`); the robot's own feedback puts the tool on the path as
    the twin does."""
    robot = open_scene_robot(scene, "emulator")
    res, plant, rows = _run(scene, tmp_path, robot)
    assert_ran_to_its_end(plant)
    assert res.completed and res.events == []
    assert_nothing_of_ours(plant)
    # the controller's counter is its own: from its arbitrary start, one per reply
    emu = robot.emulator
    assert emu.ccount_start > 10**6  # far from anything the PC could have sent
    assert plant.link.last_reply.ccount == (emu.ccount_start + emu.replied - 1) % 2**32
    assert plant.stop["reason"] == "the path's end" and not robot.emulator.active
    assert len(rows) == res.periods
    robot_q = np.array([[float(r[f"q{i}_robot_rad"]) for i in range(1, 7)] for r in rows])
    twin_q = np.array([[float(r[f"q{i}_act_rad"]) for i in range(1, 7)] for r in rows])
    assert np.abs(robot_q - twin_q).max() < plant.settings.warn_rad


def test_fault_free_lockstep_completes_under_the_warning(scene, tmp_path):
    real_time(lambda folder: _fault_free_run(scene, folder))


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


def test_a_burst_of_lost_replies_while_moving_fast_is_not_a_divergence(scene, tmp_path):
    """Five replies in a row lost while the move to the start runs at its fastest (2.35
    mm of the tool's travel a period): those periods are not compared (the last feedback
    is five periods old, 12 mm behind, past the 10 mm stop); the run goes on."""

    def check(folder):
        robot = open_scene_robot(scene, "emulator")
        robot.emulator.faults.after_packets = 148  # the move's fastest stretch (measured)
        robot.emulator.faults.drop_next = 5
        res, plant, rows = _run(scene, folder, robot)
        assert_ran_to_its_end(plant)
        assert res.completed, plant.report()
        assert robot.emulator.dropped == 5
        _assert_lost_are_dropped(plant)

    real_time(check)


def test_a_stuck_joint_stops_the_motion_safely(scene, tmp_path):
    real_time(lambda folder: _stuck_joint_run(scene, folder))


def _stuck_joint_run(scene, tmp_path):
    res, plant, rows, stops, fault_at = _faulted_run(scene, tmp_path, stuck_joint=0)
    # q1's reading frozen while the twin's q1 turns: found as that, not as the slow
    # growth of the difference, in the periods the settings give (and a few for the
    # reply's way), and logged up to the stop
    assert stops and "q1" in stops[0].detail and "not changed" in stops[0].detail, stops
    assert not res.completed and plant.link.ended
    assert 0 < plant.stopped_at_packet - fault_at <= plant.settings.stop_stuck_periods + 5
    assert len(rows) == res.periods
    assert float(rows[-1]["q1_robot_rad"]) == float(rows[-3]["q1_robot_rad"])
    # then a decelerating stop within the acceleration limit, and the end packet
    assert plant.stop["periods"] >= 1 and plant.stop["peak_accel_ratio"] <= 1.0 + 1e-9
    assert plant.robot.emulator.alarm is None and not plant.robot.emulator.active


def test_the_report_shows_the_divergence(scene, tmp_path):
    import json

    from twin.cli import main

    out = tmp_path / "run"
    argv = ["run", str(scene.path), "--robot", "emulator", "--held", "-o", str(out)]

    def check():
        assert main(argv) == 0
        summary = json.loads((out / "summary.json").read_text())
        cases = summary["cases"]
        assert "lockstep" in cases["system"] and "lockstep" not in cases["held"]
        assert (out / "report_divergence.png").stat().st_size > 10_000
        assert "report_divergence.png" in (out / "report.html").read_text()

    real_time(check)


def test_a_feedback_offset_stops_the_motion_safely(scene, tmp_path):
    offset = [0.0, 0.0, 0.0, 0.05, 0.0, 0.0]  # a bad calibration of J4

    def check(folder):
        res, plant, rows, stops, fault_at = _faulted_run(scene, folder, offset_rad=offset)
        assert stops and "diverge" in stops[0].detail
        assert 0 < plant.stopped_at_packet - fault_at <= 3  # a step fault is seen at once

    real_time(check)


def test_a_lost_link_stops_the_motion_safely(scene, tmp_path):
    def check(folder):
        res, plant, rows, stops, _ = _faulted_run(scene, folder, drop_every=1)
        assert stops and "lost in a row" in stops[0].detail
        assert len(rows) == res.periods
        assert plant.link.ended and plant.stop is not None

    real_time(check)


def test_a_reply_lost_now_and_then_is_counted_and_the_run_goes_on(scene, tmp_path):
    """One reply in a hundred lost (ten times a real network's rate): every loss is
    counted, none is ours, and the path is completed."""

    def check(folder):
        robot = open_scene_robot(scene, "emulator")
        robot.emulator.faults.loss_rate = 0.01
        res, plant, rows = _run(scene, folder, robot)
        assert_ran_to_its_end(plant)
        assert res.completed, plant.report()
        assert robot.emulator.dropped > 0
        _assert_lost_are_dropped(plant)

    real_time(check)


def test_the_controllers_missed_communications_stop_the_motion(scene, tmp_path):
    """The controller reports (TCount) a communication it could not make every 20
    periods: each warns; the tenth, within 2 s of the first, stops the motion through the
    decelerating stop."""
    real_time(lambda folder: _controller_misses_run(scene, folder))


def _controller_misses_run(scene, tmp_path):
    res, plant, rows, stops, fault_at = _faulted_run(scene, tmp_path, miss_every=20)
    # at ten or more (a stall of the machine's may add some of its own)
    assert stops and (m := re.search(r"missed (\d+) communications", stops[0].detail))
    assert int(m.group(1)) >= 10
    assert plant.link.stats.controller_misses >= 10 and plant.warnings >= 10
    # the commands went out on their ticks: the plant tells these from its own lateness
    assert plant.miss_periods.get("on_time", 0) >= 8, plant.miss_periods
    assert 0 < plant.stopped_at_packet - fault_at <= 10 * 20 + 1
    assert plant.stop["peak_accel_ratio"] <= 1.0 + 1e-9 and not plant.robot.emulator.active


class _FailingPlant(LockstepPlant):
    """A lockstep plant whose 40th period of the path raises (a bug in the loop)."""

    periods = 0

    def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
        self.periods += 1
        if self.periods == 40:
            raise RuntimeError("a bug in the loop")
        super().actuate(q_ref, q7_ref_m, q7_vel_m_s)


def test_an_exception_in_the_loop_ends_through_the_decelerating_stop(scene, tmp_path):
    real_time(lambda: _exception_run(scene))


def _exception_run(scene):
    robot = open_scene_robot(scene, "emulator")
    plant = _FailingPlant(scene, robot)
    try:
        with pytest.raises(RuntimeError, match="a bug in the loop"):
            run_case(scene, "system", initial_config(scene), plant=plant)
        assert plant.stop["reason"] == "RuntimeError: a bug in the loop"
        assert plant.stop["periods"] >= 1  # it was moving: it decelerated
        assert plant.stop["peak_accel_ratio"] <= 1.0 + 1e-9
        assert plant.link.ended and not robot.emulator.active and robot.emulator.alarm is None
    finally:
        plant.close()


class _SignalledPlant(LockstepPlant):
    """A lockstep plant that sends this process ``signum`` 100 periods into the path
    (mid-path, whatever the start took)."""

    periods = 0
    signum = 0

    def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
        import os

        self.periods += 1
        if self.periods == 100:
            os.kill(os.getpid(), self.signum)
        super().actuate(q_ref, q7_ref_m, q7_vel_m_s)


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGINT"])
def test_a_signal_ends_through_the_decelerating_stop(scene, tmp_path, signum):
    """SIGTERM (a service manager stopping us) and SIGINT (Ctrl-C) mid-path: the
    handler only sets the flag (twin.signals); the loop ends on it at the next period's
    start, through the decelerating stop and the end packet, and says so with the
    case's record (how: terminated, interrupted)."""
    import signal

    from twin.signals import SignalStopError

    def check():
        # Ctrl-C as a terminal gives it (a background job, as CI may run us, ignores it)
        old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
        robot = open_scene_robot(scene, "emulator")
        plant = _SignalledPlant(scene, robot)
        plant.signum = getattr(signal, signum)
        raised = None
        try:
            try:
                run_case(scene, "system", initial_config(scene), plant=plant)
            except SignalStopError as e:
                raised = e
            assert raised is not None, f"the run ended otherwise: {plant.stop}"
            assert raised.how == ("terminated" if signum == "SIGTERM" else "interrupted")
            assert raised.case_result.end_how == raised.how
            # the stop began at the next period's start: the signal came in period 100
            assert raised.case_result.periods == 100, raised.case_result.periods
            word = "SIGTERM" if signum == "SIGTERM" else "Ctrl-C"
            assert word in plant.stop["reason"]
            assert plant.link.ended and not robot.emulator.active
            assert plant.stop["peak_accel_ratio"] <= 1.0 + 1e-9
        finally:
            plant.close()
            signal.signal(signal.SIGINT, old_int)
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # put back

    real_time(check)


def test_a_start_outside_the_limits_is_refused(scene):
    robot = scene.robot
    q_bad = [0.0, math.radians(-60.0), -1.0, 0.0, 0.5, 0.0]  # q2 below its -30 deg
    J_bad = robot.joint_map.to_controller(q_bad).tolist()
    with MelfaEmulator(J_bad, robot.J_min_rad, robot.J_max_rad, robot.qd_max_rad_s) as emu:
        link = MelfaLink(*emu.address, period_s=scene.control.dt_s)
        plant = LockstepPlant(scene, Device("melfa://127.0.0.1", link))
        try:
            with pytest.raises(StartError, match="q2 = -60.0 deg") as raised:
                run_case(scene, "system", initial_config(scene), plant=plant)
            # nothing was sent to move it: no command, the end packet
            assert plant.stop["periods"] == 0 and not emu.active and emu.alarm is None
            assert link.ended
            # its record, of no period, is a summary.json's (it once held q7 in [inf, -inf])
            summary = case_result_of(raised.value).summary()
            assert summary["periods"] == 0 and summary["q7_range_m"] is None
            json.dumps(summary, allow_nan=False)
        finally:
            plant.close()


TURNING_PATH = """[path]
[[path.segment]]
arrive_s = 0.0
points = [
  { label = "1", r_m = [0.0, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
  { label = "2", r_m = [0.02, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [0.0, 1.0, 0.0] },
  { label = "3", r_m = [0.04, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [-1.0, 0.0, 0.0] },
  { label = "4", r_m = [0.06, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [0.0, -1.0, 0.0] },
  { label = "5", r_m = [0.08, 0.33, 0.10], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
]
"""


def test_a_joint_limit_ends_a_hardware_run_before_the_robot_is_sent_into_it(tmp_path):
    """The tool turns a full turn about its axis over 8 cm: q6 reaches its limit (its IK
    wrapping from +180 to -180 deg). The twin alone runs on through it; on
    the robot the run ends there in a decelerating stop, no command past the limit, no
    alarm."""
    text = movable_text("rv2fb_demo.toml")
    path = tmp_path / "turn.toml"
    path.write_text(text[: text.index("[path]")] + TURNING_PATH)
    real_time(lambda folder: _joint_limit_run(load_scene(path), folder))


def _joint_limit_run(scene, tmp_path):
    robot = open_scene_robot(scene, "emulator")
    res, plant, rows = _run(scene, tmp_path, robot)
    stops = [e for e in res.events if e.kind == "safe_stop"]
    assert not res.completed and stops and "joint_limit of q6" in stops[0].detail
    assert scene_limit_time(scene) == pytest.approx(res.stopped_at_s, abs=0.02)
    assert robot.emulator.alarm is None and not robot.emulator.active
    robot_q6 = [float(r["q6_robot_rad"]) for r in rows]  # as the robot reported it
    assert max(robot_q6) <= scene.robot.q_max_rad[5] + 1e-6
    assert plant.stop["peak_accel_ratio"] <= 1.0 + 1e-9


def scene_limit_time(scene) -> float:
    """When q6 reaches its limit with the joints following their references exactly."""
    res = run_case(scene, "system", initial_config(scene))
    return next(e.time_s for e in res.events if e.kind == "joint_limit" and e.joint == 6)


def test_the_loops_process_other_threads_run_above_ordinary_ones_while_it_runs(scene, tmp_path):
    """A Python thread of the loop's process that holds the interpreter's lock must not
    wait behind ordinary processes while the loop waits for it: while the loop runs, the
    process's threads at normal priority run under SCHED_FIFO at HELPER_PRIORITY (below the
    emulated controller's thread, which keeps its own), and after it they are put back."""
    import os
    import threading

    from hardware.realtime import HELPER_PRIORITY, realtime_refused

    if (why := realtime_refused()) is not None:
        pytest.skip(f"no real-time scheduling here: {why}")
    release = threading.Event()
    helper = threading.Thread(target=release.wait, name="a-helper", daemon=True)
    helper.start()
    seen: list[tuple[int, int, int, int]] = []

    class _Watched(LockstepPlant):
        def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
            if not seen:
                emu = next(t for t in threading.enumerate() if t.name == "melfa-emulator")
                seen.append(
                    (
                        os.sched_getscheduler(helper.native_id),
                        os.sched_getparam(helper.native_id).sched_priority,
                        os.sched_getscheduler(emu.native_id),
                        os.sched_getparam(emu.native_id).sched_priority,
                    )
                )
            super().actuate(q_ref, q7_ref_m, q7_vel_m_s)

    def run(folder) -> None:
        seen.clear()
        plant = _Watched(scene, open_scene_robot(scene, "emulator"))
        run_system(scene, folder, plant)

    try:
        real_time(run)  # (a start the controller's misses ended: the machine's, once more)
        assert seen, "the loop never ran a period"
        policy, prio, emu_policy, emu_prio = seen[0]
        assert (policy, prio) == (os.SCHED_FIFO, HELPER_PRIORITY), seen
        assert emu_policy == os.SCHED_FIFO and emu_prio > HELPER_PRIORITY, seen
        assert os.sched_getscheduler(helper.native_id) == os.SCHED_OTHER  # put back
    finally:
        release.set()
        helper.join(5)
