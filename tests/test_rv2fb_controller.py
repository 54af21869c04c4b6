"""The RV-2FB-D model against the controller's own joint chain (SPEC section 8)."""

from __future__ import annotations

import numpy as np

from control.kinematics import fk
from scenes import SCENES_DIR
from twin.files.robot import load_robot


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = {"y": [[c, 0, s], [0, 1, 0], [-s, 0, c]], "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}
    out = np.eye(4)
    out[:3, :3] = m[axis]
    return out


def _move(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def controller_fk(J: np.ndarray) -> np.ndarray:
    """Flange frame of the RV-2F chain as Mitsubishi describes it, zero pose straight up."""
    chain = [
        _rot("z", J[0]),
        _move(0, 0, 0.295),
        _rot("y", J[1]),
        _move(0, 0, 0.23),
        _rot("y", J[2]),
        _move(-0.05, 0, 0),
        _rot("z", J[3]),
        _move(0, 0, 0.27),
        _rot("y", J[4]),
        _move(0, 0, 0.07),
        _rot("z", J[5]),
    ]
    T = np.eye(4)
    for step in chain:
        T = T @ step
    return T


def test_model_fk_through_joint_map_equals_controller_chain():
    robot = load_robot(SCENES_DIR / "robots" / "rv2fb_d.toml")
    jmap = robot.joint_map
    assert jmap is not None
    rng = np.random.default_rng(8)
    lo, hi = np.asarray(robot.J_min_rad), np.asarray(robot.J_max_rad)
    for _ in range(500):
        J = rng.uniform(lo, hi)
        T = controller_fk(J)
        pose = fk(robot.geometry, jmap.to_model(J))
        assert np.allclose(pose.r, jmap.vector_to_model(T[:3, 3]), atol=1e-9, rtol=0)
        assert np.allclose(pose.a, jmap.vector_to_model(T[:3, 2]), atol=1e-9, rtol=0)
        assert np.allclose(pose.b, jmap.vector_to_model(T[:3, 1]), atol=1e-9, rtol=0)


def test_joint_map_round_trip():
    jmap = load_robot(SCENES_DIR / "robots" / "rv2fb_d.toml").joint_map
    J = np.random.default_rng(1).uniform(-2, 2, 6)
    assert np.allclose(jmap.to_controller(jmap.to_model(J)), J, atol=1e-12)
