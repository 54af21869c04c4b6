"""A plan that says what it cannot avoid (control/q7_foresight.py, the planned case's
``plan_predicts``): on the paper's scene and on the cell with the axis slowed to a
quarter and to 40 % of its v7, where no schedule keeps clear of everything, every event
the planned case meets was told beforehand, by kind and joint, with when the plan
expects it and the q7 speed that would have avoided it; and the judging of it."""

from __future__ import annotations

import html
import json

import pytest

from control.events import Event
from control.q7_foresight import FORESEEABLE, unannounced
from scenes import movable_text
from twin.case.loop import initial_config, run_case
from twin.cli import main
from twin.files.scene import load_scene

# (scene, its v7 [m/s], the share it is slowed to); measured: paper_sim at 25 % meets a
# wrap of q4 at 0.87 s and of q1 at 6.64 s (told at 0 and 2.0 s), at 40 % the same
# joints at 0.96 s and 6.8 s; the cell at 25 % q4's limit at 46.8 s (told 46.6 s
# before), at 40 % the boundary at 101.0 s (told at 100.3 s, when the L plate's path came)
SLOWED = [
    ("paper_sim.toml", 0.5, 0.25),
    ("paper_sim.toml", 0.5, 0.4),
    ("rv2fb_cell.toml", 0.0125, 0.25),
    ("rv2fb_cell.toml", 0.0125, 0.4),
]


def _slowed(tmp_path, name: str, v7: float, share: float):
    text = movable_text(name)
    old = f"v7_m_s = {v7} "
    assert old in text, name
    path = tmp_path / f"slowed_{round(share * 100)}_{name}"
    path.write_text(text.replace(old, f"v7_m_s = {v7 * share:.6g} "))
    return load_scene(path)


@pytest.mark.parametrize(
    ("name", "v7", "share"), SLOWED, ids=[f"{n[:-5]}-{round(s * 100)}" for n, _, s in SLOWED]
)
def test_a_slowed_axis_s_plan_tells_every_event_it_meets_beforehand(tmp_path, name, v7, share):
    scene = _slowed(tmp_path, name, v7, share)
    result = run_case(scene, "planned", initial_config(scene))
    met = [e for e in result.events if e.kind in FORESEEABLE]
    told = [e for e in result.events if e.kind == "plan_predicts"]
    # slowed, the axis cannot keep clear of everything: the case meets events
    assert met, [e.as_dict() for e in result.events]
    # every one told at least 0.5 s before, of its kind and joint, expected about then
    assert unannounced(result.events) == [], [e.as_dict() for e in result.events]
    for p in told:
        assert p.predicts in FORESEEABLE and p.at_s is not None and p.at_s >= p.time_s
        assert f"the plan meets {p.predicts}" in p.detail, p.detail
        assert p.joint is None or f"of q{p.joint} " in p.detail, p.detail
        assert "avoids it" in p.detail, p.detail  # (the speed that would, or that none does)
    # in the record as the run says it
    said = result.summary()
    assert said["events_unforeseen"] == []
    assert [e for e in said["events"] if e["kind"] == "plan_predicts"] == [
        p.as_dict() for p in told
    ]


def test_the_relay_s_events_are_all_unforeseen_and_a_late_or_wrong_telling_does_not_count():
    limit = Event("joint_limit", 10.0, 4, "q4 at its limit")
    wrap = Event("jump", 10.0, 4, "q4 steps")

    def told(at: float, kind="joint_limit", joint=4, expected=10.2):
        return Event("plan_predicts", at, joint, "", at_s=expected, predicts=kind)

    assert unannounced([limit, wrap]) == [limit, wrap]  # (nothing told: the relay's case)
    assert unannounced([told(2.0), limit, wrap]) == []  # (a wrap is a limit and a jump)
    assert unannounced([told(9.6), limit]) == [limit]  # told 0.4 s before: too late
    assert unannounced([told(2.0, joint=1), limit]) == [limit]  # another joint
    assert unannounced([told(2.0, kind="boundary"), limit]) == [limit]  # another kind
    assert unannounced([told(8.0, expected=14.0), limit]) == [limit]  # expected 4 s off
    # told long before, the expected time may be off by a quarter of the time ahead
    assert unannounced([told(0.0, expected=12.4), limit]) == []
    # what no plan can foresee is not judged
    assert unannounced([Event("q7_guard", 5.0), Event("part_slides", 6.0)]) == []


def test_the_terminal_and_the_report_say_what_was_foreseen(tmp_path, capsys):
    scene = _slowed(tmp_path, "paper_sim.toml", 0.5, 0.25)
    out = tmp_path / "run"
    assert main(["run", str(scene.path), "--kinematic", "--q7", "planned", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    told = [e for e in summary["cases"]["planned"]["events"] if e["kind"] == "plan_predicts"]
    assert told
    printed = capsys.readouterr().out
    page = (out / "report.html").read_text()
    assert 'id="foreseen"' in page
    for e in told:
        assert f"foreseen at {e['time_s']:.2f} s: {e['detail']}" in printed
        assert html.escape(e["detail"]) in page
    assert "unforeseen" not in printed  # (every event was told)
