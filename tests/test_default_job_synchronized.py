"""The default job synchronized: scenes/rv2fb_cell.toml run to its end in lockstep with
the emulated controller (CR750-D, as its manual says) and the conveyor's firmware on an
emulated board, as the README's synchronized run does it, and the same job on the twin
alone beside it: the twin alone must predict what the devices do (the same shaped
references, the same figures). Then the ways a synchronized run ends early: a segment
that cannot be sampled, SIGTERM, a robot that is not there."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenes import SCENES_DIR, movable_text
from twin.cli import main
from twin.files.scene import load_scene

from .lockstepruns import MACHINE_CAUSES, MACHINE_WARNINGS, timing_of_the_stop
from .machine import real_time
from .mcapcheck import check_case

SCENE = SCENES_DIR / "rv2fb_cell.toml"
ROOT = Path(__file__).resolve().parents[1]


# Each part's D_part bound [mm]: the goal, 0.3 (issue 37). The relay once reversed the
# belt several times a second about the margin's minimum (453 times in lockstep), each
# reversal a one-period spike of D (the cover 0.32-0.36 mm in lockstep). With the motor's
# rule (a reversal at most each second, in the relay, the board's firmware and the twin's
# belt), the program device's bends taken over 1 mm (the tool's speed no longer wavering
# with a camera contour's curvature) and the twin's camera gathering each pixel over its
# area (3 x 3 samples: the contour seen no longer hangs on where the belt stands at the
# picture against the pixel grid): measured 0.123 and 0.157 mm in lockstep, 0.117 and
# 0.157 alone (p95 0.064 and 0.056, 0.064 and 0.064). Each edge pixel its exact area
# share (area_edges) and the vision's edge halfway between the greys beside it: 0.077
# and 0.194 in lockstep, 0.076 and 0.175 alone (p95 0.049 and 0.042, 0.050 and 0.039).
_D_PART_MAX_MM = {1: 0.3, 2: 0.3}
# measured 0.08 and 0.10 in lockstep (0.30 and 0.13 before the bends over 1 mm)
_TRACKING_MAX_MM = 0.4


def scene_warn_rad() -> float:
    return load_scene(SCENE).lockstep.warn_rad


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


@pytest.fixture(scope="module")
def alone(default_job_alone):
    """The job on the twin alone: its folder and summary (the suite's one run of it,
    conftest.py)."""
    return default_job_alone


@pytest.fixture(scope="module")
def runs(request, tmp_path_factory):
    """The job on the twin alone, and synchronized with both devices (once more where the
    hypervisor stole the time a real-time run needs: see tests/machine.py). The twin
    alone asked for after the synchronized run: by then the other worker has mostly run
    it (the real-time worker is the suite's critical path)."""

    def synchronized():
        folder = tmp_path_factory.mktemp("synchronized")
        argv = ["run", str(SCENE), "--robot", "emulator", "--conveyor", "emulator"]
        assert main([*argv, "-o", str(folder)]) == 0
        summary = _summary(folder)
        _assert_nothing_of_ours(summary["cases"]["system"]["lockstep"])
        return folder, summary

    synced = real_time(synchronized)
    return request.getfixturevalue("alone"), synced


def _assert_nothing_of_ours(lockstep: dict) -> None:
    """No divergence warning; no communication the controller missed because our loop's
    work overran its cycle (ours), nor on its tick; one whose command went out late, or
    whose work filled the period only because the processor ran slow, is the machine's,
    let through (and a stop on those alone a failure of the machine's timing: run once
    more); a q7 apart only by the belt's travel while the emulated board's clock fell
    behind, the machine's; every reply arrived; nothing foreign."""
    misses = lockstep["controller_miss_periods"]
    timing_of_the_stop(lockstep["stop_reason"], misses)
    kinds = lockstep["warnings_by_kind"]
    assert set(kinds) <= MACHINE_WARNINGS, lockstep
    assert set(misses) <= MACHINE_CAUSES, lockstep
    board_behind = kinds.get("q7_board_behind", 0)
    assert lockstep["warning_periods"] - board_behind == sum(misses.values()), lockstep
    p = lockstep["packets"]
    assert p["foreign"] == 0 and p["garbage"] == 0, lockstep
    assert lockstep["stop_reason"] is None, lockstep


def test_the_synchronized_job_runs_to_its_end(runs):
    _, (folder, summary) = runs
    system = summary["cases"]["system"]
    assert system["completed"] and system["events"] == [], system["end"]
    assert system["end"]["how"] == "completed"
    assert summary["ended"] == "completed"
    assert [c["part"] for c in system["captures"]] == [1, 2]
    assert [c["part"] for c in system["contours"]] == [1, 2]
    lockstep = system["lockstep"]
    assert lockstep["stop"]["reason"] == "the path's end"
    # the references the devices are sent are already within their limits: the shaping
    # cuts nothing (what the robot is sent is the cycle's reference)
    assert system["shaping"]["limited_periods"] == 0
    assert lockstep["shaping"]["limited_periods"] == 0
    # the robot's feedback with the twin as it was at the feedback's lag: under the
    # warning (0.3 deg; measured 0.18), the TCP within a millimetre, the belt within its
    # warning
    assert lockstep["max_joint_diff_rad"] < scene_warn_rad()
    assert lockstep["max_tcp_diff_mm"] < 1.0
    assert lockstep["conveyor"]["max_q7_diff_mm"] < 1.0
    # a belt a gear motor can live with: at most 40 reversals of the relay's velocity
    # reference (10 % of v7 each way), none within 1.0 s of the one before (measured 24,
    # the shortest 1.015 s apart; 453 and 0.014 s before the motor's rule)
    assert 0 < system["q7"]["reversals"] <= 40, system["q7"]
    assert system["q7"]["reversal_gap_min_s"] >= 1.0, system["q7"]
    for c in system["contours"]:
        # the robot's own tool against the contour seen (what the real cell measures,
        # from its feedback, at the instant the feedback describes: measured 0.11 and
        # 0.07 mm), and the twin's tool against the part's true edge, within the bounds
        # above
        assert c["D_part_robot_max_mm"] <= 0.3, c
        assert c["budget"]["tracking_max_mm"] <= _TRACKING_MAX_MM, c
        assert c["D_part_max_mm"] <= _D_PART_MAX_MM[c["part"]], c
        # the robot's own tool against the part's drawing placed where the camera saw
        # it: the figure a real cell has of its tool against the part (measured 0.14 and
        # 0.18 mm; 0.36 for the cover when the feedback was judged at the wrong instant)
        assert c["D_drawing_robot_max_mm"] <= _D_PART_MAX_MM[c["part"]] + 0.05, c
        # the twin's tool against the drawing where the camera saw the part, and against
        # the true edge: apart by no more than where the camera saw it is off (the
        # vision's budget; measured 0.06 and 0.20 mm apart for the L plate in two runs,
        # its vision budget 0.4: the pixel phase above moves the contour seen, and the
        # drawing registered on it, not the true edge)
        assert abs(c["D_drawing_max_mm"] - c["D_part_max_mm"]) <= c["budget"]["vision_max_mm"], c
    page = (folder / "report.html").read_text()
    assert 'id="verdict"' in page and page.count("data:image/png") >= 8, page[:300]
    # the parts log beside the run folder: its two parts, D_drawing from the robot's
    con = sqlite3.connect(folder.parent / "parts.sqlite")
    sql = "SELECT part, verdict, D_drawing_from FROM parts WHERE run = ? ORDER BY id"
    rows = con.execute(sql, (folder.name,)).fetchall()
    assert rows == [("cover", "pass", "robot"), ("lplate", "pass", "robot")]


def test_the_twin_alone_predicts_the_synchronized_run(runs):
    """What the twin alone shows of the job is what the devices did: the same path in
    the same time, the conveyor moving in the same periods, each part's tracking within
    a tenth of a millimetre, and both parts' D_part (the picture's pixel phase no longer
    moves the contour seen by a pixel: see _D_PART_MAX_MM)."""
    (_, alone), (_, synced) = runs
    a, s = alone["cases"]["system"], synced["cases"]["system"]
    assert a["completed"] and s["completed"]
    assert a["shaping"]["limited_periods"] == s["shaping"]["limited_periods"] == 0
    # the same path, to the vision's pixel: each contour is the one seen in its picture,
    # taken with the belt where its own drive put it (to a tenth of a millimetre), and
    # the picture's pixel phase moves the contour seen (0.42 mm pixels): measured, the
    # two paths' lengths 3.6918 and 3.6937 m, 1.9 mm apart over two contours of 0.6 m
    assert abs(a["path_length_m"] - s["path_length_m"]) < 5e-3
    # the same time moving: the synchronized run also waits, in wall time, for each
    # picture's plan from the vision's worker (the twin alone waits for it in simulated
    # time), which a loaded machine makes longer (measured 5.42 s dry against 4.42); the
    # time the tool moved, measured 153.26 against 153.18 s
    dt = alone["dt_s"]
    moving_a = a["duration_s"] - a["dry_periods"] * dt
    moving_s = s["duration_s"] - s["dry_periods"] * dt
    assert abs(moving_a - moving_s) < 1.0, (moving_a, moving_s)
    assert abs(a["duration_s"] - s["duration_s"]) < 5.0
    assert abs(a["q7_moving_periods"] - s["q7_moving_periods"]) <= 0.05 * a["q7_moving_periods"]
    for ca, cs in zip(a["contours"], s["contours"], strict=True):
        ta, ts = ca["budget"]["tracking_max_mm"], cs["budget"]["tracking_max_mm"]
        assert abs(ta - ts) <= 0.1, (ca, cs)  # the tracking, predicted
        assert ca["D_part_max_mm"] <= _D_PART_MAX_MM[ca["part"]], ca
        # each part's largest and p95 predicted by the twin alone within 0.05 mm (issue
        # 37: the cover 0.117 alone against 0.123 in lockstep, p95 0.064 against 0.064;
        # the L plate 0.157 against 0.157, p95 0.064 against 0.056)
        assert abs(ca["D_part_max_mm"] - cs["D_part_max_mm"]) <= 0.05, (ca, cs)
        assert abs(ca["D_part_p95_mm"] - cs["D_part_p95_mm"]) <= 0.05, (ca, cs)
    assert a["tool_speed_min_cause"] == s["tool_speed_min_cause"]


def test_the_twin_alone_is_recorded_for_the_viewers(alone):
    """Each case's MCAP against the run's own record (tests/mcapcheck.py), in simulated
    time, with the drives' volts and amps and the camera's pictures."""
    twin, _ = alone
    scene = load_scene(SCENE)
    for case in ("held", "system"):
        msgs = check_case(twin, case, scene)
        drives = [d for _, _, d in msgs["/drives"]]
        assert any(d.HasField("U1_V") and d.U1_V != 0.0 for d in drives)


def test_the_synchronized_run_is_recorded_for_the_viewers(runs):
    """The synchronized case's MCAP against its record, on the monotonic clock, with the
    real robot's tree (from its feedback) beside the twin's."""
    _, (synced, _) = runs
    scene = load_scene(SCENE)
    msgs = check_case(synced, "system", scene, wall_clock=True)
    assert all(len(j.q_robot_rad) == 6 for _, _, j in msgs["/joints"][1:])
    assert len(msgs["/camera/image"]) == 2


def test_a_bad_robot_address_is_one_line_and_no_run_folder(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(SCENE)]
    p = subprocess.run(
        [*cmd, "--robot", "melfa://999.1.1.1:10000", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert p.returncode == 1, p.stderr
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("twincell: error")]
    assert len(errors) == 1 and "999.1.1.1" in errors[0], p.stderr
    assert "Traceback" not in p.stderr
    assert not out.exists()


def _wait_for_rows(csv_path: Path, rows: int, timeout_s: float, p=None) -> None:
    """Until the run's CSV (written as the run goes) has ``rows`` rows (``p``: the run's
    process, which must not have ended meanwhile)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if p is not None and p.poll() is not None:
            raise AssertionError(f"the run ended (exit {p.returncode}) before {rows} rows")
        if csv_path.is_file():
            with csv_path.open("rb") as f:
                if sum(1 for _ in f) > rows:
                    return
        time.sleep(0.5)
    raise AssertionError(f"{csv_path} has not {rows} rows after {timeout_s} s")


def test_sigterm_mid_path_ends_in_the_decelerating_stop_and_keeps_the_record(tmp_path):
    """A synchronized run told to stop (SIGTERM) once the arm is on the path: the
    decelerating stop, the case in summary.json with how it ended, exit non-zero."""
    tries = iter(range(2))

    def started() -> tuple:
        """The run, 10 s on its path (a run the controller's misses end before, on a
        machine that cannot hold the period, is tried once more: tests/machine.py)."""
        out = tmp_path / f"run{next(tries)}"
        cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(SCENE), "--robot", "emulator"]
        p = subprocess.Popen(
            [*cmd, "--conveyor", "emulator", "-o", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        try:
            _wait_for_rows(out / "system.csv", 1500, 180.0, p)
            p.send_signal(signal.SIGTERM)
            stdout, stderr = p.communicate(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
            for f in (p.stdout, p.stderr):  # (its pipes, however it ended)
                if not f.closed:
                    f.close()
            p.wait(30)
        return out, p, stderr

    out, p, stderr = real_time(started)
    assert p.returncode not in (0, None), stderr
    assert "SIGTERM" in stderr, stderr
    summary = _summary(out)
    system = summary["cases"]["system"]
    assert not system["completed"]
    assert system["end"]["how"] == "terminated" and "SIGTERM" in system["end"]["reason"]
    stop = system["lockstep"]["stop"]
    assert stop["periods"] >= 1 and stop["peak_accel_ratio"] <= 1.0 + 1e-9, stop
    events = [json.loads(ln) for ln in (out / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "aborted" for e in events)


def test_a_segment_that_cannot_be_sampled_is_named_and_the_record_kept(tmp_path):
    """A segment added to the scene after the first part's return to point 1, with that
    same point (it adds nothing to the path): sampled once the part's path has joined,
    while the arm is on its approach, it fails; the run ends there through the
    decelerating stop, the error names the segment, the case is in summary.json."""
    extra = """
[[path.segment]]
arrive_s = 0.6
points = [
  {label="1 twice", r_m=[0.1379, 0.2869, 0.2138], a=[0.0, 0.0, -1.0], b=[0.9989, 0.0472, 0.0]},
]
"""
    text = movable_text(SCENE)
    at = text.index("[[path.segment]]\narrive_s = 100.5")
    scene = tmp_path / "scene.toml"
    scene.write_text(text[:at] + extra.lstrip() + text[at:])
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(scene), "--robot", "emulator"]
    p = subprocess.run(
        [*cmd, "-o", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert p.returncode == 1, p.stderr
    named = "segment 3 of the scene ('1 twice', due at 0.6 s)"
    assert named in p.stderr and "Traceback" not in p.stderr, p.stderr
    system = _summary(out)["cases"]["system"]
    assert not system["completed"] and system["end"]["how"] == "error"
    assert named in system["end"]["reason"]
    assert 0.6 < system["end"]["at_s"] < 60.0  # on the way, before the contour's end
    stop = system["lockstep"]["stop"]
    assert stop["periods"] >= 1 and stop["peak_accel_ratio"] <= 1.0 + 1e-9, stop
    assert stop["reason"] != "the path's end"
    rows = (out / "system.csv").read_text().splitlines()
    assert len(rows) - 1 == system["periods"]
