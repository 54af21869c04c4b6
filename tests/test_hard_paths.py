"""The hard paths (scenes/hard/): each header says the relay fails (a joint limit, a jump,
a singularity, the boundary) and the plan does not; measured again here, kinematically,
with the plan's q7 inside the drive's range, speed and acceleration every period."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenes import SCENES_DIR
from twin.case.loop import initial_config, run_case
from twin.files.scene import load_scene

HARD = sorted((SCENES_DIR / "hard").glob("*.toml"))
FAILURES = {"joint_limit", "jump", "shoulder_singularity", "wrist_singularity", "boundary"}


def _failures(result) -> list[str]:
    return sorted({e.kind for e in result.events if e.kind in FAILURES})


def test_there_are_six_hard_paths_and_each_header_says_what_was_measured():
    assert len(HARD) >= 6
    for path in HARD:
        head = path.read_text().split("base =")[0]
        assert "relay:" in head and "plan:" in head, path.name


@pytest.mark.parametrize("path", HARD, ids=[p.stem for p in HARD])
def test_the_plan_completes_where_the_relay_fails(path: Path):
    scene = load_scene(path)
    config = initial_config(scene)
    relay = run_case(scene, "system", config)
    plan = run_case(scene, "planned", config)
    assert not relay.completed or _failures(relay), f"{path.name}: the relay did not fail"
    assert plan.completed and not _failures(plan), (path.name, [e.as_dict() for e in plan.events])
    # the plan's q7 in the drive's range and speed every period; its acceleration too
    # where the guard (the relay, a step to v7) never drove
    lim, c = scene.limits, scene.control
    assert lim.lower[6] - 1e-9 <= plan.q7_min_m and plan.q7_max_m <= lim.upper[6] + 1e-9
    assert plan.q7.speed_peak_m_s <= c.v7_m_s * (1 + 1e-9)
    if plan.guard_periods == 0:
        assert plan.q7.accel_peak_m_s2 <= c.q7_accel_m_s2 * (1 + 1e-6)
    assert plan.q7.reversals <= relay.q7.reversals


def test_the_guard_takes_over_where_the_plan_s_path_is_20_mm_off(monkeypatch):
    """The plan made over the path 20 mm from the one the arm follows (the part not where
    it was seen; here the planner's copy of the path moved along y): a margin passes the
    plan's own, the relay takes over (``q7_guard``, named with its margin and arc
    length) and the run completes; with the path where the plan has it, no guard."""
    import dataclasses

    import numpy as np

    import twin.case.q7_planning as planning

    scene = load_scene(SCENES_DIR / "hard" / "slow_reach.toml")
    config = initial_config(scene)
    assert run_case(scene, "planned", config).guard_periods == 0
    make = planning._make

    def off_by_20_mm(model, ask):
        rows = ask.rows.copy()
        rows[:, 1:4] += np.array([0.0, 0.02, 0.0])
        return make(model, dataclasses.replace(ask, rows=rows))

    monkeypatch.setattr(planning, "_make", off_by_20_mm)
    result = run_case(scene, "planned", config)
    guards = [e for e in result.events if e.kind == "q7_guard"]
    assert guards and result.guard_periods > 0
    assert "over its threshold under the plan at s =" in guards[0].detail
    assert result.completed and not _failures(result)
