"""Edge cases and bad input: typed errors that name the fault, never a NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from control.errors import (
    InputError,
    ShoulderSingularityError,
    TwincellError,
    UnreachableError,
    WristSingularityError,
)
from control.kinematics import ArmGeometry, fk, ik, ik_all
from tests.conftest import PAPER_SIM, RV2FB

GEOMS = st.sampled_from([PAPER_SIM, RV2FB])
ANGLES = st.lists(st.floats(-math.pi, math.pi), min_size=6, max_size=6)
CONFIGS = st.tuples(st.sampled_from([0, 1, -1]), st.sampled_from([1, -1]), st.sampled_from([1, -1]))


@settings(max_examples=300, deadline=None)
@given(geom=GEOMS, q=ANGLES, config=CONFIGS)
def test_ik_never_returns_nan(geom, q, config):
    pose = fk(geom, q)
    try:
        out = ik(geom, pose.r, pose.a, pose.b, config)
    except (ShoulderSingularityError, WristSingularityError):
        return
    assert np.all(np.isfinite(out))


@settings(max_examples=200, deadline=None)
@given(geom=GEOMS, q=ANGLES, k3=st.sampled_from([1, -1]), q4=st.floats(-math.pi, math.pi))
def test_wrist_singular_keeps_previous_q4(geom, q, k3, q4):
    q = list(q)
    q[4] = 0.0  # q5 = 0: joints 4 and 6 aligned
    if abs(math.sin(q[2] + geom.theta)) < 1e-3:
        return  # arm stretched: the boundary, where q2, q3 themselves lose precision
    pose = fk(geom, q)
    rho = math.hypot(pose.wrist[0], pose.wrist[1])
    if rho < 1e-6:
        return
    # The configuration q itself is in (q5 = 0 fits either k3).
    radial = geom.L2 * math.cos(q[1]) - geom.d23 * math.sin(q[1] + q[2])
    radial += geom.L3 * math.cos(q[1] + q[2])
    config = (0 if radial > 0 else 1, 1 if math.sin(q[2] + geom.theta) > 0 else -1, k3)
    with pytest.raises(WristSingularityError) as err:
        ik(geom, pose.r, pose.a, pose.b, config)
    assert "q_prev" in str(err.value)
    prev = np.zeros(6)
    prev[3] = q4
    out = ik(geom, pose.r, pose.a, pose.b, config, q_prev=prev)
    assert out[3] == q4
    back = fk(geom, out)
    assert np.abs(back.r - pose.r).max() < 1e-9
    assert np.abs(back.b - pose.b).max() < 1e-9


@settings(max_examples=200, deadline=None)
@given(
    geom=GEOMS,
    frac=st.floats(0.2, 0.9),
    side=st.sampled_from([1.0, -1.0]),
    q1=st.floats(-3.0, 3.0),
    q6=st.floats(-3.0, 3.0),
)
def test_shoulder_singular_keeps_previous_q1(geom, frac, side, q1, q6):
    # Tool pointing down with the wrist centre on the z' axis.
    L = geom.reach_m
    R = np.array([0.0, 0.0, geom.L1 + side * frac * L])
    a = np.array([0.0, 0.0, -1.0])
    b = np.array([math.cos(q6), math.sin(q6), 0.0])
    r = R + geom.L4 * a
    with pytest.raises(ShoulderSingularityError):
        ik(geom, r, a, b, (0, -1, 1))
    prev = np.zeros(6)
    prev[0] = q1
    try:
        out = ik(geom, r, a, b, (0, -1, 1), q_prev=prev)
    except WristSingularityError:
        return
    assert out[0] == q1
    back = fk(geom, out)
    assert np.abs(back.r - r).max() < 1e-9
    assert np.abs(back.a - a).max() < 1e-9


@settings(max_examples=200, deadline=None)
@given(geom=GEOMS, scale=st.floats(1.001, 10.0), direction=st.floats(-3.0, 3.0))
def test_out_of_reach_is_typed_and_carries_data(geom, scale, direction):
    R = np.array([0.0, 0.0, geom.L1]) + scale * geom.reach_m * np.array(
        [math.cos(direction), math.sin(direction), 0.0]
    )
    a = np.array([0.0, 0.0, 1.0])
    r = R + geom.L4 * a
    with pytest.raises(UnreachableError) as err:
        ik(geom, r, a, np.array([1.0, 0.0, 0.0]), (0, -1, 1))
    assert err.value.distance_m > err.value.reach_max_m
    assert isinstance(err.value, TwincellError)
    assert ik_all(geom, r, a, np.array([1.0, 0.0, 0.0])) == {}


GOOD = (np.array([0.3, 0.5, 0.6]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))


@settings(max_examples=200, deadline=None)
@given(
    norm=st.floats(0.0, 3.0).filter(lambda v: abs(v - 1.0) > 1e-5), which=st.sampled_from([1, 2])
)
def test_non_unit_vectors_are_named(norm, which):
    args = list(GOOD)
    args[which] = args[which] * norm
    with pytest.raises(InputError, match="expected a unit vector") as err:
        ik(PAPER_SIM, *args, (0, -1, 1))
    assert err.value.name == "ab"[which - 1]


@settings(max_examples=200, deadline=None)
@given(tilt=st.floats(1e-4, math.pi / 2))
def test_non_orthogonal_vectors_are_named(tilt):
    b = np.array([0.0, math.sin(tilt), math.cos(tilt)])
    with pytest.raises(InputError, match="orthogonal"):
        ik(PAPER_SIM, GOOD[0], GOOD[1], b, (0, -1, 1))


@pytest.mark.parametrize("which", [0, 1, 2])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_named(which, bad):
    args = [v.copy() for v in GOOD]
    args[which][1] = bad
    with pytest.raises(InputError, match="finite") as err:
        ik(PAPER_SIM, *args, (0, -1, 1))
    assert err.value.name == "rab"[which]


@pytest.mark.parametrize(
    "value", [np.zeros(2), np.zeros(4), np.zeros((3, 1)), "abc", None, [1.0, "x", 2.0]]
)
def test_wrong_shapes_are_named(value):
    with pytest.raises(InputError, match="^r: "):
        ik(PAPER_SIM, value, GOOD[1], GOOD[2], (0, -1, 1))


@pytest.mark.parametrize("config", [(2, 1, 1), (0, 0, 1), (0, 1), "abc", (0, 1, 1, 1)])
def test_bad_config_is_named(config):
    with pytest.raises(InputError, match="^config: "):
        ik(PAPER_SIM, *GOOD, config)


def test_fk_rejects_bad_q():
    with pytest.raises(InputError, match="^q: "):
        fk(PAPER_SIM, [0.0] * 5)
    with pytest.raises(InputError, match="finite"):
        fk(PAPER_SIM, [0.0, 0.0, math.nan, 0.0, 0.0, 0.0])


def test_geometry_rejects_bad_lengths():
    with pytest.raises(InputError, match="L2"):
        ArmGeometry(0.5, -0.5, 0.5, 0.1)
    with pytest.raises(InputError, match="L1"):
        ArmGeometry(math.nan, 0.5, 0.5, 0.1)


def test_shapes_are_checked_per_vector():
    """Nine numbers in the wrong places are not a frame, even though nine numbers came."""
    with pytest.raises(InputError, match="^r: "):
        ik(PAPER_SIM, np.zeros(9), np.zeros(0), np.zeros(0), (0, -1, 1))
    with pytest.raises(InputError, match="^a: "):
        ik(PAPER_SIM, GOOD[0], np.array([0.0, 1.0, 0.0, 0.0]), GOOD[2][:2], (0, -1, 1))
    # Integer and list input is accepted like float arrays.
    q = ik(PAPER_SIM, GOOD[0].tolist(), [int(v) for v in GOOD[1]], GOOD[2].tolist(), [0, -1, 1])
    assert q.shape == (6,)
