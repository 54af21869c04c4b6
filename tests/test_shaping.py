"""The reference shaping between the control cycle and the devices: what keeps within
the limits comes through unchanged; what does not is held at the limits, the speeds and
the accelerations; the stop decelerates within them, all joints together."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.shaping import JointShaper

DT = 0.0071
LO = [-math.pi, -0.5, -2.8, -1.9, -2.1, -math.pi]
HI = [2.6, 3.1, 0.0, math.pi, 2.1, math.pi]
V = [5.2, 2.6, 5.2, 7.8, 7.8, 12.5]  # [rad/s]
T_ACC = 0.2


def _shaper() -> JointShaper:
    return JointShaper(LO, HI, V, T_ACC, DT)


def _rates(cmds: np.ndarray):
    v = np.diff(cmds, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    return v, a


def test_a_reference_within_every_limit_comes_through_unchanged():
    rng = np.random.default_rng(0)
    t = np.arange(2000) * DT
    amp, w, ph = rng.uniform(0.2, 0.5, 6), rng.uniform(0.5, 2.0, 6), rng.uniform(0, 6, 6)
    centre = 0.5 * (np.array(LO) + np.array(HI))
    ref = centre + amp * (1.0 - np.cos(np.outer(t, w) + 0.0 * ph)) - amp  # from rest
    s = _shaper()
    s.reset(ref[0])
    out = np.array([s.step(r) for r in ref])
    assert np.abs(out - ref).max() < 1e-12
    assert s.limited == 0 and s.peak_accel_ratio < 1.0


def test_the_ik_wrap_at_a_limit_is_held_there_not_run_the_long_way_round():
    """q6 runs up to +pi and its reference wraps to -pi + 0.05: the command stops at the
    limit, within the acceleration limit, and never moves towards -pi."""
    s = _shaper()
    q = [0.0, 1.0, -1.0, 0.0, 1.0, math.pi - 0.3]
    s.reset(q)
    refs, cmds = [], []
    for k in range(200):
        q6 = math.pi - 0.3 + 2.0 * k * DT
        q6 = q6 - 2 * math.pi if q6 > math.pi else q6  # the IK's wrap
        refs.append([*q[:5], q6])
        cmds.append(s.step(refs[-1]))
    cmds = np.array(cmds)
    assert cmds[:, 5].max() <= math.pi + 1e-12
    assert cmds[-1, 5] == pytest.approx(math.pi, abs=1e-9)  # held at the limit
    v, a = _rates(cmds)
    assert np.all(v[:, 5] >= -1e-9)  # it never turned back the long way
    assert np.abs(a[:, 5]).max() <= V[5] / T_ACC * (1 + 1e-9)
    assert s.limited > 0


def test_a_step_is_run_within_the_speed_and_the_acceleration():
    s = _shaper()
    s.reset([0.0, 1.0, -1.0, 0.0, 1.0, 0.0])
    goal = [2.0, 1.0, -1.0, 0.0, 1.0, 0.0]
    cmds = np.array([s.step(goal) for _ in range(300)])
    v, a = _rates(np.vstack([[0.0, 1.0, -1.0, 0.0, 1.0, 0.0]] * 2 + list(cmds)))
    assert np.abs(v[:, 0]).max() <= V[0] * (1 + 1e-9)
    assert np.abs(a[:, 0]).max() <= V[0] / T_ACC * (1 + 1e-9)
    assert cmds[-1, 0] == pytest.approx(2.0, abs=1e-9)
    assert cmds[:, 0].max() <= 2.0 + 1e-9  # no overshoot
    assert np.all(cmds[:, 1:] == cmds[0, 1:])


def test_a_reference_running_into_a_limit_brakes_in_time():
    """q3 driven at full speed up through its limit of 0: the command slows within the
    acceleration limit and stops at 0."""
    s = _shaper()
    s.reset([0.0, 1.0, -2.0, 0.0, 1.0, 0.0])
    cmds = []
    for k in range(300):
        cmds.append(s.step([0.0, 1.0, -2.0 + V[2] * k * DT, 0.0, 1.0, 0.0]))
    cmds = np.array(cmds)
    v, a = _rates(cmds)
    assert cmds[:, 2].max() <= 0.0
    assert cmds[-1, 2] == pytest.approx(0.0, abs=1e-9)
    assert np.abs(a[:, 2]).max() <= V[2] / T_ACC * (1 + 1e-6)


def test_the_stop_decelerates_all_joints_together_within_the_limit():
    s = _shaper()
    q0 = np.array([0.0, 1.0, -1.0, 0.0, 1.0, 0.0])
    s.reset(q0)
    vel = np.array([1.0, -0.5, 0.8, 2.0, 0.0, -3.0])  # a steady move, within the speeds
    for k in range(1, 100):
        s.step(q0 + vel * k * DT)
    assert s.v == pytest.approx(vel.tolist(), rel=1e-9)
    cmds = [list(s.q)]
    for _ in range(200):
        cmds.append(s.stop_step())
        if s.at_rest:
            break
    assert s.at_rest
    cmds = np.array(cmds)
    v = np.diff(cmds, axis=0) / DT
    a = np.diff(np.vstack([vel, v]), axis=0) / DT
    assert np.all(np.abs(a) <= np.array(V) / T_ACC * (1 + 1e-9))
    # on the line it was moving along: every period's step is parallel to vel
    for step in np.diff(cmds, axis=0):
        if np.linalg.norm(step) > 1e-12:
            assert np.allclose(step / np.linalg.norm(step), vel / np.linalg.norm(vel))
    # it takes the time the hardest-pressed joint needs, no more
    t_need = max(abs(vel) / (np.array(V) / T_ACC))
    assert len(cmds) - 1 <= math.ceil(t_need / DT) + 1


def test_the_compiled_shaper_is_the_python_one_to_the_bit():
    """control.shaping_core's period against the Python it replaced (tests/shaping_reference):
    the same commands, speeds, peaks and count of limited periods to the bit, over random
    limits and references that wander, jump, wrap past +-pi and run past the limits, with
    decelerating stops between; and its remainder is math.remainder's, halfway cases
    included."""
    from control.shaping_core import remainder

    from .shaping_reference import PythonShaper

    rng = np.random.default_rng(7)
    for x, y in [(3.0, 2.0), (1.0, 2.0), (5.0, 2.0), (-3.0, 2.0), (-0.0, 2.0), (7.0, 2.0)]:
        assert math.copysign(1.0, remainder(x, y)) * remainder(x, y) == math.copysign(
            1.0, math.remainder(x, y)
        ) * math.remainder(x, y)
        assert remainder(x, y) == math.remainder(x, y)
    for x in rng.normal(0.0, 20.0, 20000):
        assert remainder(x, 2 * math.pi) == math.remainder(x, 2 * math.pi), x
    for trial in range(12):
        n = 6
        lo = rng.uniform(-3.3, -0.2, n)
        hi = lo + rng.uniform(0.5, 6.0, n)
        v = rng.uniform(1.0, 12.0, n)
        args = (lo.tolist(), hi.tolist(), v.tolist(), rng.uniform(0.05, 0.5), DT)
        margin = float(rng.uniform(0.0, 0.01))
        a, b = JointShaper(*args, margin_rad=margin), PythonShaper(*args, margin_rad=margin)
        q0 = rng.uniform(lo, hi)
        a.reset(q0.tolist()), b.reset(q0.tolist())
        ref = q0.copy()
        for k in range(1500):
            ref = ref + rng.normal(0.0, 0.02, n)
            if rng.random() < 0.01:
                ref = ref + rng.choice([-2 * math.pi, 2 * math.pi, 3.0], n)
            if rng.random() < 0.01:
                ref = rng.uniform(lo - 1.0, hi + 1.0)
            if k % 500 > 470:  # a stop now and then
                got, want = a.stop_step(), b.stop_step()
            else:
                got, want = a.step(ref.tolist()), b.step(ref.tolist())
            assert got == want and a.v == b.v, (trial, k)
            assert a.peak_accel_ratio == b.peak_accel_ratio, (trial, k)
            assert a.peak_speed_ratio == b.peak_speed_ratio, (trial, k)
            assert a.limited == b.limited and a.at_rest == b.at_rest, (trial, k)
