"""The hard paths (scenes/hard/): each header says the relay fails (a joint limit, a jump,
a singularity, the boundary) and the plan does not; measured again here, kinematically,
with the plan's q7 inside the drive's range, speed and acceleration every period."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenes import SCENES_DIR
from twin.files.scene import load_scene
from twin.runs.case import initial_config, run_case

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
