"""The event detector (control.events, its compiled step in control.core): each event
once on entry, again only after its condition ended; a +-pi joint's wrap; a jump's
consecutive periods one event; the largest step over its speed."""

from __future__ import annotations

import math

import pytest

from control.events import EventDetector, EventSettings
from control.limits import JointLimits

LIMITS = JointLimits(
    lower=(-2.0, -1.5, -1.0, -math.pi, -2.0, -math.pi, 0.0),
    upper=(2.0, 1.5, 2.5, math.pi, 2.0, math.pi, 1.0),
)
QD_MAX = (1.0, 1.0, 1.0, 2.0, 2.0, 2.0)
DT = 0.01
J_CALM = (0.5, 0.2, 0.2, 0.1)


def _run(detector, refs):
    """(time, kind, joint, detail) of every event over references (q, q7, J) by period."""
    out = []
    for k, (q, q7, J) in enumerate(refs):
        for e in detector.update(k * DT, q, q7, J):
            out.append((k, e.kind, e.joint, e.detail))
    return out


def test_a_limit_is_an_event_on_entry_and_again_after_leaving_it():
    det = EventDetector(LIMITS, QD_MAX, DT, EventSettings(limit_tol_rad=1e-3))
    q1 = [0.0, 1.995, 1.9995, 1.9995, 1.9, 1.9995]  # within 1 mm-rad of 2.0 from period 2
    refs = [((v, 0, 0, 0, 0, 0), 0.5, J_CALM) for v in q1]
    assert [(k, kind, j) for k, kind, j, _ in _run(det, refs) if kind == "joint_limit"] == [
        (2, "joint_limit", 1),
        (5, "joint_limit", 1),
    ]
    q7 = [0.5, 0.9999, 0.9999, 0.5]
    det = EventDetector(LIMITS, QD_MAX, DT)
    events = _run(det, [((0, 0, 0, 0, 0, 0), v, J_CALM) for v in q7])
    assert [(k, j) for k, kind, j, _ in events] == [(1, 7)]
    assert "at its limit (+0.9999)" in events[0][3]


def test_a_wrap_at_pi_is_a_limit_event_and_a_jump():
    det = EventDetector(LIMITS, QD_MAX, DT)
    q6 = [3.10, 3.13, -3.13, -3.11]
    events = _run(det, [((0, 0, 0, 0, 0, v), 0.5, J_CALM) for v in q6])
    assert [(k, kind, j) for k, kind, j, _ in events] == [(2, "joint_limit", 6), (2, "jump", 6)]
    assert "wraps from one limit to the other" in events[0][3]
    assert "steps -6.2600 rad" in events[1][3]


def test_consecutive_jumping_periods_are_one_jump_and_the_largest_step_is_kept():
    det = EventDetector(LIMITS, QD_MAX, DT, EventSettings(jump_factor=2.0))
    # q2 allows 1 rad/s: 0.01 rad a period, a jump beyond 0.02
    q2 = [0.0, 0.005, 0.05, 0.10, 0.105, 0.2]
    events = _run(det, [((0, v, 0, 0, 0, 0), 0.5, J_CALM) for v in q2])
    assert [(k, kind, j) for k, kind, j, _ in events] == [(2, "jump", 2), (5, "jump", 2)]
    assert det.max_step_ratio == pytest.approx(0.095 / 0.01)


def test_the_singularities_on_entry():
    det = EventDetector(LIMITS, QD_MAX, DT, EventSettings(shoulder_J2=0.99, wrist_J3=0.95))
    Js = [
        (0.5, 0.98, 0.5, 0.1),
        (0.5, 0.995, 0.96, 0.1),
        (0.5, 0.999, 0.97, 0.1),
        (0.5, 0.5, 0.5, 0.1),
    ]
    Js += [(0.5, 0.99, 0.95, 0.1)]
    events = _run(det, [((0, 0, 0, 0, 0.01, 0), 0.5, J) for J in Js])
    assert [(k, kind) for k, kind, _, _ in events] == [
        (1, "shoulder_singularity"),
        (1, "wrist_singularity"),
        (4, "shoulder_singularity"),
        (4, "wrist_singularity"),
    ]
    assert events[1][3] == "J3 = 0.9600, q5 = +0.0100"
