"""The paper's simulation scenario, kinematically (SPEC section 7), and the run folder."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from scenes import SCENES_DIR, movable_text
from twin.case.loop import initial_config, run_case
from twin.cli import main
from twin.files.scene import load_scene
from twin.files.toml import DataFileError

SCENE = SCENES_DIR / "paper_sim.toml"


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


def test_automatic_configuration_is_the_papers(scene):
    assert initial_config(scene) == (0, -1, 1)


def test_held_q7_meets_the_papers_sequence_and_stops(scene):
    res = run_case(scene, "held", (0, -1, 1))
    assert not res.completed and res.stopped_at_s is not None
    first = {}
    for e in res.events:
        first.setdefault(e.kind, e.time_s)
    # q4 at its limit (the k4 flip) first, then R over O', then q5 = 0, then q1 at its
    # limit, then the boundary, which ends the run.
    q4_limit = min(e.time_s for e in res.events if e.kind == "joint_limit" and e.joint == 4)
    assert q4_limit == first["joint_limit"]
    q1_after_wrist = [
        e.time_s
        for e in res.events
        if e.kind == "joint_limit" and e.joint == 1 and e.time_s > first["wrist_singularity"]
    ]
    assert q4_limit < first["shoulder_singularity"] < first["wrist_singularity"]
    assert q1_after_wrist and q1_after_wrist[0] < first["boundary"]
    assert res.events[-1].kind == "boundary"
    assert res.s_reached_m < res.path_length_m


def test_system_has_no_event_and_completes_within_speed_and_q7_limits(scene):
    res = run_case(scene, "system", (0, -1, 1))
    assert res.events == []
    assert res.completed and res.s_reached_m == pytest.approx(res.path_length_m)
    # Every joint reference step within what the joint can move in one period.
    assert res.max_step_ratio <= 1.0
    assert scene.limits.lower[6] <= res.q7_min_m <= res.q7_max_m <= scene.limits.upper[6]
    assert res.q7_max_m - res.q7_min_m > 0.1  # the rail did the work


def test_held_events_fall_at_the_designed_points(scene):
    """Each event of the held case happens near the point the scene's comment names."""
    from control.path import SplinePath

    path = SplinePath()
    for seg in scene.segments:
        path.append(seg.waypoints)
    c = scene.control
    at = {label: s / c.tool_speed_m_s + c.speed_ramp_s / 2 for label, s in path.labels}
    res = run_case(scene, "held", (0, -1, 1))
    first = {}
    for e in res.events:
        first.setdefault((e.kind, e.joint), e.time_s)
    assert at["1"] < first[("joint_limit", 4)] < at["2"]
    assert first[("shoulder_singularity", None)] == pytest.approx(at["3"], abs=0.1)
    assert first[("wrist_singularity", None)] == pytest.approx(at["4"], abs=0.1)
    q1_wrap = min(
        e.time_s
        for e in res.events
        if e.kind == "joint_limit" and e.joint == 1 and e.time_s > at["4"]
    )
    # The wrist centre crosses x = 0 a few centimetres after the tool passes point 5.
    assert q1_wrap == pytest.approx(at["5"], abs=0.2)
    assert at["6"] <= first[("boundary", None)] < at["7"]


def test_run_command_writes_the_documented_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(SCENE), "--kinematic", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] and set(summary["cases"]) == {"held", "system"}
    for case in ("held", "system"):
        c = summary["cases"][case]
        assert isinstance(c["completed"], bool)
        for e in c["events"]:
            assert e["kind"] in {
                "joint_limit",
                "jump",
                "shoulder_singularity",
                "wrist_singularity",
                "boundary",
            }
            assert isinstance(e["time_s"], float)
        with (out / f"{case}.csv").open() as f:
            header = next(csv.reader(f))
        needed = ["t_s", "x_m", "y_m", "z_m", "q7_m", "J1", "J2", "J3", "J4"]
        needed += [f"q{i}_rad" for i in range(1, 7)]
        assert set(needed) <= set(header)
    held = summary["cases"]["held"]
    assert held["completed"] is False
    # the indicators' largest: J3's where q5 came nearest 0 (the wrist singularity's
    # event at J3 >= 0.99), and the boundary stops the held case on no contour (no camera)
    rows = np.genfromtxt(out / "held.csv", delimiter=",", names=True)
    for j in ("J1", "J2", "J3", "J4"):
        assert held["indicators_max"][j] == pytest.approx(np.nanmax(rows[j]), abs=1e-6)
    assert held["indicators_max"]["J3"] >= 0.99 and "wrist_singularity" in held["events_by_kind"]
    assert held["end"]["on_contour"] is None and held["end"]["how"] == "stopped"
    assert (out / "joints.png").stat().st_size > 10_000
    assert str(out) in capsys.readouterr().out


def test_bad_scene_names_file_and_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(movable_text(SCENE).replace("tool_speed_m_s = 0.5", "tool_speed = 0.5"))
    with pytest.raises(DataFileError) as err:
        load_scene(bad)
    assert err.value.key == "control.tool_speed_m_s"
    assert main(["run", str(bad), "--kinematic", "-o", str(tmp_path / "r")]) == 1
    assert "control.tool_speed_m_s" in capsys.readouterr().err


def test_unreachable_first_point_is_refused_before_running(tmp_path, capsys):
    first = 'label = "1", r_m = [0.443704, 0.670278, 0.156296]'
    assert first in SCENE.read_text()
    text = movable_text(SCENE).replace(first, 'label = "1", r_m = [3.0, 3.0, 0.25]')
    bad = tmp_path / "far.toml"
    bad.write_text(text)
    assert main(["run", str(bad), "--kinematic", "-o", str(tmp_path / "r")]) == 1
    assert "out of reach" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_cli_help_and_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert "twincell" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "summary.json" in capsys.readouterr().out
