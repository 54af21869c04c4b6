"""Lockstep with the conveyor board: the real firmware on the emulated board over a pty,
with and without the emulated robot (UDP on 127.0.0.1), against the twin."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from scenes import SCENES_DIR, movable_text
from twin.case.loop import initial_config, run_case
from twin.files.scene import load_scene
from twin.plants.devices import open_scene_conveyor, open_scene_robot
from twin.plants.kinematic import KinematicPlant
from twin.plants.lockstep import LockstepPlant

from . import contents
from .lockstepruns import (
    assert_nothing_of_ours,
    assert_ran_to_its_end,
    run_system,
)
from .machine import real_time

_ROWS_BEFORE_FAULT = 280  # the case's rows on disk when a fault comes: 2 s of 7.1 ms periods


def _robot_and_conveyor_run(tmp_path):
    """rv2fb_demo's whole path: the relay moves the belt 0.13 m; the board follows it and
    the twin's belt agrees with the board's to well under the warning."""
    scene = load_scene(SCENES_DIR / "rv2fb_demo.toml")
    plant = LockstepPlant(
        scene, open_scene_robot(scene, "emulator"), open_scene_conveyor(scene, "emulator")
    )
    res, rows = run_system(scene, tmp_path, plant)
    assert_ran_to_its_end(plant)
    assert res.completed and res.events == []
    assert_nothing_of_ours(plant)
    assert res.q7_min_m < -0.1  # the conveyor really moved
    board_q7 = [float(r["q7_conveyor_m"]) for r in rows]
    assert min(board_q7) < -0.1
    # the cycle was fed the board's q7 between its encoder's counts (twin.plants.belt):
    # never far from the board's reading, and without its steps of whole counts (52 um,
    # one or two a period at 12.5 mm/s), which would jerk the joints' references
    fed = np.array([float(r["q7_m"]) for r in rows])
    board = np.array(board_q7)
    assert np.max(np.abs(fed - board)) < 0.6e-3
    jerk_fed, jerk_board = np.abs(np.diff(fed, 2)).mean(), np.abs(np.diff(board, 2)).mean()
    assert jerk_fed < 0.25 * jerk_board, (jerk_fed, jerk_board)
    assert max(float(r["div_q7_mm"]) for r in rows) < plant.settings.warn_q7_m * 1000
    report = plant.report()
    assert report["conveyor"]["garbage"] == 0 and report["conveyor"]["refused"] == 0
    # the board's own count: no encoder error, no line refused, and a reply dropped (its
    # send buffer still full with the last) only where two references came close
    # together: after a period the loop was late for
    counters = report["conveyor"]["board_counters"]
    assert counters["encoder_errors"] == 0 and counters["lines_refused"] == 0, counters
    assert counters["replies_dropped"] <= report["late_cycles"], report


def test_robot_and_conveyor_in_lockstep_with_the_twin(tmp_path):
    real_time(lambda folder: _robot_and_conveyor_run(folder))


@pytest.fixture(scope="module")
def short_scene(tmp_path_factory):
    text = movable_text("rv2fb_demo.toml")
    path = tmp_path_factory.mktemp("conveyor") / "demo.toml"
    path.write_text(text)
    return load_scene(path)


@pytest.mark.parametrize("fault", ["unplug", "reset_board"])
def test_a_board_lost_mid_run_stops_the_motion_safely(short_scene, tmp_path, fault):
    """The conveyor alone (no robot): the board disappears or resets 2 s in; the run
    ends in a safe stop that says why, and the log holds every period up to it."""
    real_time(lambda folder: _board_lost_run(short_scene, folder, fault))


def _board_lost_run(scene, tmp_path, fault):
    conveyor = open_scene_conveyor(scene, "emulator")
    plant = LockstepPlant(scene, None, conveyor)
    # the fault once the case is 2 s on its path (its log's rows on disk), not at a time
    # from the start, which the start's own length (sampling, the move to the start, the
    # settling) would make vary
    seen: list[int] = []
    done = threading.Event()

    def inject() -> None:
        log = tmp_path / "system.csv"
        while not done.wait(0.01):
            if not log.is_file():
                continue
            with log.open("rb") as f:
                rows = sum(1 for _ in f) - 1
            if rows >= _ROWS_BEFORE_FAULT:
                seen.append(rows)
                getattr(conveyor.emulator, fault)()
                return

    thread = threading.Thread(target=inject, daemon=True)
    thread.start()
    try:
        res, rows = run_system(scene, tmp_path, plant)
    finally:
        done.set()
        thread.join(5)
    assert seen, "the case ended before its log had its first rows"
    assert not res.completed
    assert "the conveyor" in plant.stop_reason
    assert ("reset" if fault == "reset_board" else "port failed") in plant.stop_reason
    stops = [e for e in res.events if e.kind == "safe_stop"]
    assert len(stops) == 1
    assert len(rows) == res.periods
    assert float(rows[-1]["t_s"]) == pytest.approx(stops[0].time_s, abs=scene.control.dt_s)
    # after the fault (the case was at least at the last row seen when it came: the
    # period whose row completed the flush, whose command then went out), and soon after
    t_seen = (seen[0] - 1) * scene.control.dt_s
    assert t_seen <= stops[0].time_s < t_seen + 1.0


def test_the_command_line_refuses_a_conveyor_on_a_rail_cell(tmp_path, capsys):
    from twin.cli import main

    code = main(
        ["run", str(SCENES_DIR / "paper_sim.toml"), "--conveyor", "emulator", "-o", str(tmp_path)]
    )
    assert code == 1
    assert "a rail, not a conveyor" in capsys.readouterr().err
    code = main(
        ["run", str(SCENES_DIR / "rv2fb_demo.toml"), "--conveyor", "tcp://x", "-o", str(tmp_path)]
    )
    assert code == 1
    assert "expected serial://" in capsys.readouterr().err


class _Until(LockstepPlant):
    """A lockstep plant that ends the run itself ``until_s`` in (a test's end: through
    the decelerating stop, as any end)."""

    until_s = 14.0
    periods = 0

    def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
        super().actuate(q_ref, q7_ref_m, q7_vel_m_s)
        self.periods += 1
        if self.periods * self.scene.control.dt_s >= self.until_s:
            self._stop("the test's end")


def _default_job_run(tmp_path):
    """The default job's first part (scenes/rv2fb_cell.toml, the cover) in lockstep with
    the emulated robot and board, its first 14 s (the camera's worker starts, renders,
    sees and plans: 8 s measured here with 3 x 3 samples a pixel) (at the scene's 25
    mm/s the contour starts a minute in): the picture due 0.3 s in is rendered, seen and
    its path sampled in the camera worker while the loop holds its period; the path joins
    some periods later, and ahead of the scene's segment of 0.5 s (the order things
    arrived in: the contour where a run in simulated time, which waits for the worker,
    puts it)."""
    text = movable_text("rv2fb_cell.toml")
    text = text[: text.index("[[part]]\n# The production")] + text[text.index("[camera]") :]
    text = text[: text.index("[[path.segment]]\narrive_s = 100.5")]
    path = tmp_path / "cover.toml"
    path.write_text(text)
    scene = load_scene(path)
    plant = _Until(
        scene, open_scene_robot(scene, "emulator"), open_scene_conveyor(scene, "emulator")
    )
    (tmp_path / "lockstep").mkdir(exist_ok=True)
    res, rows = run_system(scene, tmp_path / "lockstep", plant)
    assert plant.stop_reason == "the test's end", plant.report()
    assert_nothing_of_ours(plant)
    (shot,) = res.captures
    assert shot.path_at_s > shot.time_s + scene.control.dt_s  # not in the period it was taken
    contents.picture(tmp_path / "lockstep" / "system_camera.png", contents.camera_size(scene))
    waited = run_case(scene, "system", initial_config(scene), plant=KinematicPlant(scene))
    (_, s0, s1, *_), ((_, s0_waited, s1_waited, *_),) = res.contours[0], waited.contours
    # (the other order would put the contour 0.26 m further along: 3 -> 1 -> approach)
    assert abs(s0 - s0_waited) < 0.005 and abs(s1 - s1_waited) < 0.005


def test_the_default_job_in_lockstep_plans_its_picture_outside_the_loop(tmp_path):
    real_time(lambda folder: _default_job_run(folder))


class _ShortPlant(LockstepPlant):
    """The conveyor alone, the path ended after 150 periods; ``slow``: its twin 0.5 s slow
    to start (as a robot link's start or a heavy twin can be)."""

    periods = 0
    slow = False

    def start(self, q_start, q7_m):
        if self.slow:
            slow, self.twin.start = self.twin.start, lambda *a: (time.sleep(0.5), slow(*a))[1]
        super().start(q_start, q7_m)

    def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
        super().actuate(q_ref, q7_ref_m, q7_vel_m_s)
        self.periods += 1
        if self.periods == 150:
            self._stop("enough for this test")


def test_the_belt_is_enabled_last_so_a_slow_start_does_not_trip_its_watchdog(short_scene, tmp_path):
    def check(folder):
        plant = _ShortPlant(short_scene, None, open_scene_conveyor(short_scene, "emulator"))
        plant.slow = True
        res, rows = run_system(short_scene, folder, plant)
        assert plant.stop_reason == "enough for this test", plant.stop_reason
        assert plant.periods == 150 and not plant.conveyor.state.faults
        assert plant.report()["conveyor"]["refused"] == 0

    real_time(check)


def test_a_scene_with_a_home_switch_homes_the_belt_before_the_run(tmp_path):
    """``[lockstep] belt_home_q7_mm``: the board homes on its switch (the emulated one 5 cm
    below where its belt powers on), the belt is moved to the scene's q7 start, and the
    run goes on with the board's q7 and the twin's agreeing."""
    text = movable_text("rv2fb_demo.toml")
    text = text.replace("[lockstep]\n", "[lockstep]\nbelt_home_q7_mm = -280.0\n")
    path = tmp_path / "homed.toml"
    path.write_text(text)
    scene = load_scene(path)
    assert scene.lockstep.belt_home_q7_m == -0.28

    def check(folder):
        plant = _ShortPlant(scene, None, open_scene_conveyor(scene, "emulator"))
        emu = plant.conveyor_device.emulator
        res, rows = run_system(scene, folder, plant)
        assert plant.stop_reason == "enough for this test", plant.stop_reason
        assert plant.conveyor.home_q7_m == -0.28 and plant.conveyor.state.homed
        # the belt went down to the switch, then up to the start: at q7 start it stands
        # q7_start + 0.28 m above the switch
        x_start = -0.05 + (scene.q7_start_m + 0.28)
        assert min(h.x_m for h in emu.history) < -0.045
        assert float(rows[0]["q7_conveyor_m"]) == pytest.approx(scene.q7_start_m, abs=0.5e-3)
        assert any(abs(h.x_m - x_start) < 0.5e-3 for h in emu.history)

    real_time(check)
