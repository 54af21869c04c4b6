"""Indicators J1..J4: the general forms reduce to the paper's, batch equals scalar."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.configuration import NoConfigurationError, choose_config
from control.errors import TwincellError
from control.indicators import (
    Thresholds,
    indicators,
    indicators_batch,
    j1_joint_limits,
    j1_symmetric,
    j4_boundary,
    j4_boundary_plain,
)
from control.kinematics import fk, ik, ik_all
from control.limits import JointLimits
from scenes import SCENES_DIR
from tests.conftest import PAPER_SIM, RV2FB
from twin.files.robot import load_robot

PI_LIMITS = JointLimits.symmetric(math.pi, -2.0, 2.0)


def test_general_forms_reduce_to_the_papers():
    rng = np.random.default_rng(5)
    for q in rng.uniform(-math.pi, math.pi, (500, 6)):
        assert math.isclose(j1_joint_limits(q, None, PI_LIMITS), j1_symmetric(q), abs_tol=1e-12)
        assert math.isclose(j4_boundary(PAPER_SIM, q[2], PI_LIMITS), j4_boundary_plain(q[2]))


def test_q7_counts_in_j1():
    q = np.zeros(6)
    assert j1_joint_limits(q, 0.0, PI_LIMITS) == 0.0
    assert j1_joint_limits(q, 1.5, PI_LIMITS) == pytest.approx(0.75)
    assert j1_joint_limits(q, -2.0, PI_LIMITS) == pytest.approx(1.0)


def test_rv2fb_boundary_form_23():
    robot = load_robot(SCENES_DIR / "robots" / "rv2fb_d.toml")
    limits = JointLimits(robot.q_min_rad + (-0.3,), robot.q_max_rad + (0.4,))
    theta = RV2FB.theta
    assert j4_boundary(RV2FB, -theta, limits) == pytest.approx(1.0)  # stretched
    assert j4_boundary(RV2FB, limits.lower[2], limits) == pytest.approx(0.0)
    q3 = -1.0
    expected = 1 - (q3 + theta) / (limits.lower[2] + theta)
    assert j4_boundary(RV2FB, q3, limits) == pytest.approx(expected)


def test_j2_is_one_on_the_axis_and_zero_at_full_reach():
    # Wrist centre above the base.
    R = np.array([0.0, 0.0, 1.2])
    a, b = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    q = ik(PAPER_SIM, R + 0.15 * a + np.array([1e-7, 0, 0]), a, b, (0, -1, 1))
    assert pytest.approx(1.0, abs=1e-6) == indicators(PAPER_SIM, PI_LIMITS, q, 0.0).J2
    stretched = indicators(PAPER_SIM, PI_LIMITS, [0.0, 0.0, 0.0, 0.0, 1.0, 0.0], 0.0)
    assert pytest.approx(0.0, abs=1e-12) == stretched.J2
    assert pytest.approx(1.0) == stretched.J4
    assert pytest.approx(1 - 1 / math.pi) == stretched.J3


@pytest.mark.parametrize("geom", [PAPER_SIM, RV2FB], ids=["plain", "rv2fb"])
def test_batch_equals_scalar(geom):
    rng = np.random.default_rng(6)
    q = rng.uniform(-math.pi, math.pi, (200, 6))
    q7 = rng.uniform(-2, 2, 200)
    J = indicators_batch(geom, PI_LIMITS, q, q7)
    for i in range(200):
        ref = indicators(geom, PI_LIMITS, q[i], q7[i]).as_tuple()
        assert np.allclose(J[i], ref, atol=1e-12)
    # J2 from the joint angles equals J2 from the FK's wrist centre.
    for i in range(20):
        R = fk(geom, q[i]).wrist
        assert J[i, 1] == pytest.approx(1 - math.hypot(R[0], R[1]) / geom.reach_m, abs=1e-12)


def test_margin_uses_each_threshold():
    from control.indicators import Indicators

    ind = Indicators(0.5, 0.5, 0.5, 0.75)
    assert ind.margin(Thresholds(0.8, 0.8, 0.8, 0.7)) == pytest.approx(0.05)
    assert ind.margin(Thresholds(0.8, 0.8, 0.8, 0.8)) == pytest.approx(-0.05)


def test_choose_config_prefers_the_lowest_worst_indicator():
    q_true = np.array([0.2, 0.6, -1.6, 0.3, 1.4, 0.2])
    pose = fk(PAPER_SIM, q_true)
    choice = choose_config(PAPER_SIM, PI_LIMITS, pose.r, pose.a, pose.b)
    assert len(choice.scores) == 8
    # the worst indicator of each of the eight solutions, computed here from ik_all
    worst = {
        K: max(indicators(PAPER_SIM, PI_LIMITS, q, 0.0).as_tuple())
        for K, q in ik_all(PAPER_SIM, pose.r, pose.a, pose.b).items()
    }
    assert len(worst) == 8
    assert choice.config == min(worst, key=worst.get)
    assert choice.worst == pytest.approx(min(worst.values()))
    q = ik(PAPER_SIM, pose.r, pose.a, pose.b, choice.config)
    assert max(indicators(PAPER_SIM, PI_LIMITS, q, 0.0).as_tuple()) == pytest.approx(choice.worst)


def test_choose_config_respects_limits():
    robot = load_robot(SCENES_DIR / "robots" / "rv2fb_d.toml")
    limits = JointLimits(robot.q_min_rad + (-0.3,), robot.q_max_rad + (0.4,))
    q_true = np.array([0.3, 0.8, -1.2, 0.4, 1.0, 0.3])
    pose = fk(RV2FB, q_true)
    choice = choose_config(RV2FB, limits, pose.r, pose.a, pose.b)
    q = ik(RV2FB, pose.r, pose.a, pose.b, choice.config)
    assert limits.violations(q, 0.0) == []
    far = pose.r + np.array([0.0, 5.0, 0.0])
    with pytest.raises(NoConfigurationError, match="out of reach"):
        choose_config(RV2FB, limits, far, pose.a, pose.b)


@pytest.mark.parametrize("geom", [PAPER_SIM, RV2FB], ids=["plain", "rv2fb"])
def test_fast_function_with_the_ik_wrist_radius_equals_the_public_one(geom):
    """The control cycle passes the IK's rho to J2; it must give the same J2 as q does."""
    from control.indicators import indicator_function
    from control.kinematics import _solve

    limits = JointLimits(
        (-3.0, -2.5, -2.9, -3.1, -2.0, -3.0, -0.5), (3.0, 2.4, 0.4, 3.1, 2.0, 3.0, 0.7)
    )
    values = indicator_function(geom, limits)
    rng = np.random.default_rng(11)
    for q_true in rng.uniform(-math.pi, math.pi, (100, 6)):
        pose = fk(geom, q_true)
        frame = [*pose.r.tolist(), *pose.a.tolist(), *pose.b.tolist()]
        try:
            sol = _solve(geom, *frame, 0, -1, 1, None, None)
        except TwincellError:
            continue
        q7 = float(rng.uniform(-0.5, 0.7))
        slow = indicators(geom, limits, sol[:6], q7).as_tuple()
        assert np.allclose(values(sol[:6], q7, sol[7]), slow, atol=1e-12)
        assert np.allclose(values(np.asarray(sol[:6]), q7), slow, atol=1e-12)
