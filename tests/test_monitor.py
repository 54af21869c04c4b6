"""The divergence monitor on its own: the robot's feedback against the twin's history,
each period, with the RV-2FB-D's geometry and the default job's thresholds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes import SCENES_DIR
from twin.files.scene import load_scene
from twin.plants.monitor import DivergenceMonitor


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENES_DIR / "rv2fb_cell.toml")


def _monitor(scene) -> DivergenceMonitor:
    return DivergenceMonitor(scene.lockstep, scene.robot.geometry)


def _sweep(n: int, rate_rad: float, q5: float = 0.8) -> np.ndarray:
    """The twin's joints over ``n`` periods: every joint turning at ``rate_rad`` a
    period (q5 about ``q5``)."""
    k = np.arange(n)[:, None]
    base = np.array([0.1, 0.3, 1.2, 0.0, q5, 0.2])
    return base + rate_rad * k * np.array([1.0, 0.5, -0.5, 0.3, 0.2, 1.0])


def _feed(mon, twin, robot, q7: float = 0.0):
    """Compare period by period; the first stop reason and its period, the kinds warned."""
    for i in range(len(twin)):
        why = mon.compare(list(robot[i]), list(twin[i]), q7, q7)
        if why is not None:
            return why, i
    return None, None


def test_a_fast_joint_one_period_behind_is_not_apart(scene):
    """The feedback is the twin one period before: at 0.5 deg a period (past the 0.3 deg
    warning if compared with the twin of now) nothing warns, and the judged difference is
    nil."""
    mon = _monitor(scene)
    twin = _sweep(200, math.radians(0.5))
    robot = np.vstack([twin[:1], twin[:-1]])
    assert _feed(mon, twin, robot) == (None, None)
    assert mon.warnings == 0 and mon.max_joint_diff_rad < 1e-12
    assert mon.max_lag_periods == 1


def test_an_offset_past_the_stop_is_a_divergence_of_that_joint(scene):
    mon = _monitor(scene)
    twin = _sweep(100, math.radians(0.05))
    robot = np.vstack([twin[:1], twin[:-1]])
    robot[50:, 2] += math.radians(2.0)  # q3 2 deg off from period 50
    why, at = _feed(mon, twin, robot)
    assert at == 50 and "q3" in why and "diverge" in why


def test_a_small_offset_warns_and_does_not_stop(scene):
    mon = _monitor(scene)
    twin = _sweep(100, math.radians(0.05))
    robot = np.vstack([twin[:1], twin[:-1]])
    robot[50:, 1] += math.radians(0.6)
    assert _feed(mon, twin, robot) == (None, None)
    assert mon.warnings_by_kind.get("joints") == 50


def test_a_frozen_reading_stops_after_its_periods(scene):
    """q1's feedback stays the same while the twin's q1 turns 0.02 deg a period: well
    under the warning for many periods, but it is stuck."""
    mon = _monitor(scene)
    twin = _sweep(100, math.radians(0.02))
    robot = np.vstack([twin[:1], twin[:-1]])
    robot[40:, 0] = robot[40, 0]
    why, at = _feed(mon, twin, robot)
    assert "q1" in why and "not changed" in why
    assert at == 40 + scene.lockstep.stop_stuck_periods
    # the twin still too: a reading that does not change is no fault
    mon = _monitor(scene)
    still = np.repeat(twin[:1], 100, axis=0)
    assert _feed(mon, still, still) == (None, None)


def test_replies_that_come_ever_later_stop_the_motion(scene):
    """From period 60 on the feedback falls behind by one more period every two (a
    controller whose replies queue up): the monitor finds the lag it matches and stops
    once it is two or more periods past the nominal for the periods its settings say."""
    mon = _monitor(scene)
    twin = _sweep(200, math.radians(0.1))
    lag = np.array([1 if i < 60 else 1 + (i - 60) // 2 for i in range(200)])
    robot = twin[np.maximum(np.arange(200) - lag, 0)]
    why, at = _feed(mon, twin, robot)
    assert why is not None and "periods old" in why, why
    # lag 3 from period 64: stop_late_periods of them, and not before
    assert at == 64 + scene.lockstep.stop_late_periods - 1
    assert mon.max_lag_periods >= 3


def test_near_the_wrist_q4_and_q6_are_judged_by_the_tool(scene):
    """At q5 = 2 deg, q4 and q6 counter-rotated by 2 deg leave the tool's frame nearly
    where it was: no stop and no warning of the joints; at q5 = 60 deg the same is a
    rotation of the tool the monitor stops on."""
    for q5_deg, stops in ((2.0, False), (60.0, True)):
        mon = _monitor(scene)
        twin = _sweep(80, 0.0, q5=math.radians(q5_deg))
        robot = np.vstack([twin[:1], twin[:-1]])
        robot[30:, 3] += math.radians(2.0)
        robot[30:, 5] -= math.radians(2.0)
        why, at = _feed(mon, twin, robot)
        if stops:
            assert why is not None and at == 30, why
        else:
            assert why is None and "joints" not in mon.warnings_by_kind
            assert mon.max_rot_diff_rad < math.radians(0.1)


def test_the_belt_apart_stops(scene):
    mon = _monitor(scene)
    assert mon.compare(None, [0.0] * 6, 0.0021, 0.0) is None
    assert mon.warnings_by_kind == {"q7": 1}
    why = mon.compare(None, [0.0] * 6, 0.0061, 0.0)
    assert why is not None and "q7" in why


def test_a_frozen_belt_count_stops_once_the_twin_moved_the_warning(scene):
    """The twin's belt at 12.5 mm/s and the board's count stopped at period 20: the stop
    comes when the twin is the q7 warning's distance on (1 mm, 12 periods), not at the
    5 mm divergence; a count that keeps changing at a small lag does not stop."""
    step = 0.0125 * scene.control.dt_s
    for frozen in (True, False):
        mon = _monitor(scene)
        why = None
        for i in range(200):
            twin7 = i * step
            board = (min(i, 20) if frozen else max(i - 3, 0)) * step
            why = mon.compare(None, [0.0] * 6, board, twin7)
            if why is not None:
                break
        if frozen:
            assert "has not changed" in why
            assert i == 20 + math.floor(scene.lockstep.stop_frozen_q7_m / step) + 1
        else:
            assert why is None


def test_the_tool_frame_is_fks(scene):
    from control.kinematics import fk, tool_frame

    geom = scene.robot.geometry
    rng = np.random.default_rng(2)
    for q in rng.uniform(-2.5, 2.5, (50, 6)):
        f, t = fk(geom, q), tool_frame(geom.ik_array, q)
        assert np.allclose(t[0], f.r, atol=1e-12) and np.allclose(t[1], f.a, atol=1e-12)
        assert np.allclose(t[2], f.b, atol=1e-12)
        assert np.allclose(t[3], np.cross(f.a, f.b), atol=1e-12)


def test_a_belt_count_that_is_only_late_is_not_a_frozen_one(scene):
    """The board's lines stop coming for eight periods (a stalled port, the machine) while
    the twin's belt goes on at 50 mm/s, 2.8 mm in all, then come again with the count
    moving: no frozen-belt stop. The same eight periods with the lines coming, fresh,
    and the count not changing: it stops."""
    step = 0.05 * scene.control.dt_s
    for lines_come in (False, True):
        mon = _monitor(scene)
        why = None
        for i in range(40):
            stalled = 10 <= i < 18
            board = (min(i, 10) if stalled else i - 1) * step
            share = 1.0 if lines_come or not stalled else 0.0
            why = mon.compare(None, [0.0] * 6, board, i * step, board_share=share)
            if why is not None:
                break
        if lines_come:
            assert why is not None and "has not changed" in why and i < 18
        else:
            assert why is None, why


def test_a_belt_count_judged_in_the_boards_own_time(scene):
    """The board's clock running at a third of the PC's (an emulated board on a loaded
    machine): a count that stands still is frozen only once the twin's belt went the
    threshold in the board's time, three times as far in the twin's."""
    step = 0.05 * scene.control.dt_s
    thr = scene.lockstep.stop_frozen_q7_m
    for share in (1.0, 1.0 / 3.0):
        mon = _monitor(scene)
        for i in range(60):
            why = mon.compare(None, [0.0] * 6, min(i, 10) * step, i * step, board_share=share)
            if why is not None:
                break
        assert why is not None and "has not changed" in why
        assert i == 10 + math.floor(thr / (step * share) + 1e-9) + 1, (share, i)


def test_a_q7_warning_the_boards_own_lag_explains_is_counted_as_the_boards(scene):
    """The twin's belt at 50 mm/s; the board's belt stands for 6 periods while its clock
    stands too (an emulated board the machine did not run), then goes on that far behind:
    its q7 warnings are the board's lag (``q7_board_behind``). The same belt lagging
    while the board's clock goes on (its states fresh each period, its count creeping)
    is ours (``q7``); and a divergence twice what the lag explains is ours as well."""
    dt = scene.control.dt_s
    step = 0.05 * dt
    warn = scene.lockstep.warn_q7_m
    assert 6 * step > warn  # (the lag's divergence is past the warning)
    for clock_stands, extra, kind in (
        (True, 0.0, "q7_board_behind"),
        (False, 0.0, "q7"),
        (True, 6 * step, "q7"),
    ):
        mon = _monitor(scene)
        for i in range(40):
            paused = 10 <= i < 16
            behind = 0 if i < 10 else min(i - 10, 6)
            board = (i - behind) * step - (extra if i >= 16 else 0.0) + (i % 2) * 1e-6
            share = 0.0 if (paused and clock_stands) else 1.0
            assert mon.compare(None, [0.0] * 6, board, i * step, board_share=share) is None
        kinds = set(mon.warnings_by_kind)
        assert kinds == {kind} if not extra else kind in kinds, (clock_stands, extra, kinds)
        if clock_stands:
            assert mon.max_board_behind_periods == pytest.approx(6.0)


def test_a_belt_standing_ahead_of_the_twins_is_not_a_frozen_one(scene):
    """The board's belt stands 0.5 mm ahead of the twin's (where the reference is: a board
    that caught up after a pause waits for it) while the twin's goes on at 10 mm/s, past
    the frozen-count distance, to it: no stop; the count then standing behind the twin's
    belt as long: it stops."""
    step = 0.01 * scene.control.dt_s
    thr = scene.lockstep.stop_frozen_q7_m
    ahead = 0.5e-3
    assert thr < ahead < scene.lockstep.warn_q7_m
    mon = _monitor(scene)
    why = None
    for i in range(80):
        twin = i * step
        board = 10 * step + ahead if twin < 10 * step + ahead else twin
        if i > 40:
            board = 41 * step  # (stands behind now: a jam)
        why = mon.compare(None, [0.0] * 6, board, twin, board_share=1.0)
        if why is not None:
            break
    assert why is not None and "has not changed" in why, why
    assert i == 41 + math.floor(thr / step + 1e-9) + 1, i
