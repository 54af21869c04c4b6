"""The relay's logic on hand-made cases, and the control cycle on a rail and a conveyor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.cycle import AxisScheme, ControlCycle
from control.errors import InputError
from control.indicators import Thresholds
from control.kinematics import fk, ik
from control.limits import JointLimits
from control.path import PathSample
from control.relay import Relay
from tests.conftest import PAPER_SIM

IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def test_switch_off_below_threshold():
    relay = Relay(0.5)
    d = relay.decide(-0.1, -0.2)
    assert not d.switch_on and d.velocity_m_s == 0.0


def test_direction_toward_lower_margin():
    assert Relay(0.5).decide(0.1, 0.05).velocity_m_s == 0.5  # + lowers m: move +
    assert Relay(0.5).decide(0.1, 0.15).velocity_m_s == -0.5  # + raises m: move -


def test_unreachable_plus_moves_the_other_way():
    assert Relay(0.5).decide(0.1, math.inf).velocity_m_s == -0.5


def test_deadband_keeps_the_switch_on():
    relay = Relay(0.5, deadband=0.05)
    assert relay.decide(0.01, 0.0).switch_on
    assert relay.decide(-0.03, 0.0).switch_on  # inside the band: stays on
    assert not relay.decide(-0.06, 0.0).switch_on
    assert not relay.decide(-0.03, 0.0).switch_on  # off until m > 0 again


def test_relay_rejects_bad_settings():
    with pytest.raises(InputError):
        Relay(0.0)
    with pytest.raises(InputError):
        Relay(0.5, deadband=-1.0)


def _cycle(kind: str, hold: bool = False) -> ControlCycle:
    axis = AxisScheme(kind, (1.0, 0.0, 0.0), IDENTITY, (0.0, 0.0, 0.0))
    limits = JointLimits.symmetric(math.pi, -1.0, 1.0)
    return ControlCycle(
        PAPER_SIM,
        limits,
        Thresholds(0.5, 0.8, 0.8, 0.7),
        (0, -1, 1),
        axis,
        Relay(0.2),
        0.001,
        0.001,
        hold_q7=hold,
    )


@pytest.mark.parametrize(("kind", "sign"), [("rail", -1.0), ("conveyor", 1.0)])
def test_arm_references_use_the_measured_q7(kind, sign):
    q_true = np.array([0.3, 0.5, -1.4, 0.4, 1.1, 0.2])
    pose = fk(PAPER_SIM, q_true)
    q7 = 0.2
    r_path = pose.r - sign * q7 * np.array([1.0, 0.0, 0.0])  # so that r' = pose.r at q7
    ref = PathSample(tuple(r_path), tuple(pose.a), tuple(pose.b), 0.0)
    out = _cycle(kind).step(ref, q7, q7)
    assert np.allclose(out.q, q_true, atol=1e-9)
    assert np.allclose(out.r_base, pose.r, atol=1e-12)


def test_cycle_moves_q7_when_an_indicator_is_past_its_threshold():
    q_true = np.array([2.0, 0.5, -1.4, 0.4, 1.1, 0.2])  # J1 = 2/pi > 0.5
    pose = fk(PAPER_SIM, q_true)
    ref = PathSample(tuple(pose.r), tuple(pose.a), tuple(pose.b), 0.0)
    cycle = _cycle("rail")
    out = cycle.step(ref, 0.0, 0.0)
    assert out.switch_on and abs(out.q7_velocity_m_s) == 0.2
    assert out.q7_ref_m == pytest.approx(out.q7_velocity_m_s * 0.001)
    # Moving the way the relay chose lowers J1.
    q_moved = ik(
        PAPER_SIM, pose.r - out.q7_ref_m * np.array([1.0, 0, 0]), pose.a, pose.b, (0, -1, 1)
    )
    assert abs(q_moved[0]) < abs(q_true[0])
    held = _cycle("rail", hold=True).step(ref, 0.0, 0.0)
    assert not held.switch_on and held.q7_ref_m == 0.0


def test_cycle_reports_the_boundary():
    ref = PathSample((0.0, 3.0, 0.5), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 0.0)
    out = _cycle("rail").step(ref, 0.0, 0.0)
    assert out.q is None and out.margin == math.inf
