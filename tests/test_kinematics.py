"""FK -> IK -> FK round trips over all eight configurations, both schemes."""

from __future__ import annotations

import numpy as np
import pytest

from control.ik_batch import ik_batch
from control.kinematics import CONFIGURATIONS, fk, ik, ik_all


def _wrapped(d: np.ndarray) -> np.ndarray:
    return (d + np.pi) % (2 * np.pi) - np.pi


def test_round_trip_all_configurations(geom):
    rng = np.random.default_rng(0)
    for _ in range(3000):
        q = rng.uniform(-np.pi, np.pi, 6)
        pose = fk(geom, q)
        sols = ik_all(geom, pose.r, pose.a, pose.b)
        assert len(sols) == 8
        recovered = 0
        for qs in sols.values():
            back = fk(geom, qs)
            assert np.abs(back.r - pose.r).max() < 1e-9
            assert np.abs(back.a - pose.a).max() < 1e-9
            assert np.abs(back.b - pose.b).max() < 1e-9
            assert np.all(np.abs(qs) <= np.pi + 1e-12)
            recovered += np.abs(_wrapped(qs - q)).max() < 1e-7
        assert recovered == 1, (q, sols)


def test_configuration_signs_match_their_definition(geom):
    """k2 is the sign of s3 (before the offset), k3 the sign of q5, k1 the shoulder side."""
    rng = np.random.default_rng(1)
    for _ in range(500):
        pose = fk(geom, rng.uniform(-np.pi, np.pi, 6))
        for (k1, k2, k3), q in ik_all(geom, pose.r, pose.a, pose.b).items():
            assert np.sign(np.sin(q[2] + geom.theta)) == k2
            assert np.sign(q[4]) == k3
            R = pose.wrist
            front = -np.arctan2(R[0], R[1])
            assert np.isclose(np.cos(q[0] - front), 1.0 if k1 == 0 else -1.0)


def test_paper_sign_rule_of_q4_agrees(geom):
    """The atan2 form of q4 has the sign of (14): sign(k3 k4 k5)."""
    rng = np.random.default_rng(2)
    for _ in range(500):
        pose = fk(geom, rng.uniform(-np.pi, np.pi, 6))
        a = pose.a
        for (_, _, k3), q in ik_all(geom, pose.r, pose.a, pose.b).items():
            s23, c5 = np.sin(q[1] + q[2]), np.cos(q[4])
            k4 = a[2] - s23 * c5
            k5 = np.pi / 2 - abs(_wrapped(q[1] + q[2]))
            if abs(k4) > 1e-6 and abs(k5) > 1e-6:
                assert (1 if k3 * k4 * k5 >= 0 else -1) == np.sign(q[3])


def test_ik_matches_ik_all_for_either_sign_of_k1(geom):
    rng = np.random.default_rng(3)
    pose = fk(geom, rng.uniform(-np.pi, np.pi, 6))
    sols = ik_all(geom, pose.r, pose.a, pose.b)
    for (k1, k2, k3), q in sols.items():
        assert np.allclose(ik(geom, pose.r, pose.a, pose.b, (k1, k2, k3)), q)
        assert np.allclose(ik(geom, pose.r, pose.a, pose.b, (-k1, k2, k3)), q)


@pytest.mark.parametrize("config", CONFIGURATIONS)
def test_batch_equals_scalar(geom, config):
    rng = np.random.default_rng(4)
    poses = [fk(geom, q) for q in rng.uniform(-np.pi, np.pi, (300, 6))]
    r = np.array([p.r for p in poses])
    a = np.array([p.a for p in poses])
    b = np.array([p.b for p in poses])
    res = ik_batch(geom, r, a, b, config)
    assert res.valid.all()
    ref = np.array([ik(geom, r[i], a[i], b[i], config) for i in range(len(r))])
    assert (res.q == ref).all()  # one set of formulas, one atan2: the same numbers


def test_batch_flags_unreachable_and_singular(geom):
    far = np.array([[0.0, 5.0, 1.0]])
    a = np.array([[0.0, 1.0, 0.0]])
    b = np.array([[0.0, 0.0, 1.0]])
    res = ik_batch(geom, far, a, b, (0, -1, 1))
    assert not res.reachable[0] and not res.valid[0]
    assert np.all(np.isfinite(res.q))
    # Wrist centre straight above the base: shoulder singular.
    up = np.array([[0.0, 0.0, geom.L1 + 0.5 * geom.reach_m + geom.L4]])
    res = ik_batch(geom, up, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]), (0, 1, 1))
    assert res.shoulder_singular[0] and not res.valid[0]
    assert np.all(res.q == 0.0)


def test_batch_refuses_a_bad_frame_naming_its_row(geom):
    """The frames are checked in the compiled loop; a bad one is refused with what is
    wrong and where (a NaN, a vector that is not a unit one, two that are not at right
    angles), never solved."""
    from control.errors import InputError

    rng = np.random.default_rng(5)
    poses = [fk(geom, q) for q in rng.uniform(-np.pi, np.pi, (20, 6))]
    r = np.array([p.r for p in poses])
    a = np.array([p.a for p in poses])
    b = np.array([p.b for p in poses])
    for name, row, change, says in (
        ("r", 3, lambda v: np.nan, "row 3"),
        ("a", 7, lambda v: 1.01 * v, "row 7 has norm 1.01"),
        ("b", 11, lambda v: (v + 0.01 * a[11]) / np.linalg.norm(v + 0.01 * a[11]), "row 11"),
    ):
        arrays = {"r": r.copy(), "a": a.copy(), "b": b.copy()}
        arrays[name][row] = change(arrays[name][row])
        with pytest.raises(InputError, match=says):
            ik_batch(geom, arrays["r"], arrays["a"], arrays["b"], (0, -1, 1))
    assert ik_batch(geom, r, a, b, (0, -1, 1)).q.shape == (20, 6)


def test_the_batchs_atan2_is_maths_to_two_ulp():
    """The batch's vectorised atan2 (control.ik_core.atan2_select) against math.atan2: random
    pairs of one scale (every ratio, both reductions) and over 600 orders of magnitude,
    and the signed zeros and axes exactly."""
    import math

    from control import ik_core

    rng = np.random.default_rng(6)
    wide = 10.0 ** rng.uniform(-300, 300, (2, 50_000))  # |y| / |x| anything
    y = np.concatenate([rng.standard_normal(200_000), rng.standard_normal(50_000) * wide[0]])
    x = np.concatenate([rng.standard_normal(200_000), rng.standard_normal(50_000) * wide[1]])
    got = np.empty_like(y)
    ik_core.atan2_many(y, x, got)
    want = np.array([math.atan2(v, u) for v, u in zip(y, x, strict=True)])
    assert (np.abs(got - want) <= 2.0 * np.spacing(np.abs(want))).all()
    for v in (0.0, -0.0, 1.0, -1.0, 1e-300):
        for u in (0.0, -0.0, 1.0, -1.0, 1e-300):
            e = math.atan2(v, u)
            g = ik_core.atan2_select(v, u)
            assert g == e and math.copysign(1.0, g) == math.copysign(1.0, e), (v, u)
