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
    assert np.abs(res.q - ref).max() < 1e-9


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
