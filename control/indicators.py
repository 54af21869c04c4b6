"""The four indicator functions of SPEC section 4; each tends to 1 at a bad position.

- J1, joint limits, (22): max over q1..q7 of 2 |q_i - q_ci| / (q_imax - q_imin); with
  limits of +-pi on q1..q6 and q7 left out this is the paper's (16), max |q_i| / pi.
- J2, shoulder singularities, (17): 1 - rho / (L2 + L3e), rho the wrist centre's
  distance from the z' axis.
- J3, wrist singularity, (18): 1 - |q5| / pi.
- J4, workspace boundary, (23): 1 - (q3 + theta) / (q3_lim + theta), q3_lim the limit of
  q3 on the side the arm bends to; for the plain scheme with limits +-pi this is (19),
  1 - |q3| / pi, and for the RV-2FB-D (q3 < -theta) exactly (23).

Everything in [rad], [m] and the base frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from control.kinematics import ArmGeometry
from control.limits import JointLimits

__all__ = [
    "Indicators",
    "Thresholds",
    "indicator_function",
    "indicator_values",
    "indicators",
    "indicators_batch",
    "j1_joint_limits",
    "j1_symmetric",
    "j2_shoulder",
    "j3_wrist",
    "j4_boundary",
    "j4_boundary_plain",
]

_PI = math.pi


@dataclass(frozen=True)
class Thresholds:
    """Thresholds J_ith of the four indicators (paper's experiment: 0.8, 0.8, 0.8, 0.7)."""

    J1: float = 0.8
    J2: float = 0.8
    J3: float = 0.8
    J4: float = 0.7

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.J1, self.J2, self.J3, self.J4)


class Indicators(NamedTuple):
    """Values of J1..J4 at one pose (a named tuple: cheap to make in the control cycle)."""

    J1: float
    J2: float
    J3: float
    J4: float

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.J1, self.J2, self.J3, self.J4)

    def margin(self, thresholds: Thresholds) -> float:
        """m = max_i (J_i - J_ith): positive when some indicator is past its threshold."""
        return max(
            self.J1 - thresholds.J1,
            self.J2 - thresholds.J2,
            self.J3 - thresholds.J3,
            self.J4 - thresholds.J4,
        )


def j1_symmetric(q: Sequence[float]) -> float:
    """(16): max over q1..q6 of |q_i| / pi, for limits of +-pi."""
    return max(abs(v) for v in q[:6]) / _PI


def j1_joint_limits(q: Sequence[float], q7: float | None, limits: JointLimits) -> float:
    """(22): max over q1..q6 (and q7 unless None) of 2 |q_i - q_ci| / |q_imax - q_imin|."""
    center, half = limits.center, limits.half_range
    worst = max(abs(q[i] - center[i]) / half[i] for i in range(6))
    if q7 is not None:
        worst = max(worst, abs(q7 - center[6]) / half[6])
    return worst


def _arm_radius(geom: ArmGeometry, q2: float, q3: float) -> float:
    """Distance of the wrist centre from the z' axis [m], from the arm's joint angles."""
    q23 = q2 + q3
    return abs(geom.L2 * math.cos(q2) - geom.d23 * math.sin(q23) + geom.L3 * math.cos(q23))


def j2_shoulder(geom: ArmGeometry, wrist_radius_m: float) -> float:
    """(17): 1 - rho / (L2 + L3e), rho the wrist centre's distance from z' [m]."""
    return 1.0 - wrist_radius_m / geom.reach_m


def j3_wrist(q5: float) -> float:
    """(18): 1 - |q5| / pi."""
    return 1.0 - abs(q5) / _PI


def j4_boundary_plain(q3: float) -> float:
    """(19): 1 - |q3| / pi, the plain scheme's boundary indicator."""
    return 1.0 - abs(q3) / _PI


def j4_boundary(geom: ArmGeometry, q3: float, limits: JointLimits) -> float:
    """(23): 1 - (q3 + theta) / (q3_lim + theta), q3_lim the limit on the arm's side."""
    bend = q3 + geom.theta
    lim = limits.lower[2] if bend <= 0.0 else limits.upper[2]
    return 1.0 - bend / (lim + geom.theta)


def indicator_function(
    geom: ArmGeometry, limits: JointLimits
) -> Callable[[Sequence[float], float | None], tuple[float, float, float, float]]:
    """``f(q, q7, wrist_radius_m=None) -> (J1, J2, J3, J4)`` for one arm and its limits.

    The control cycle's fast path: constants bound once, plain floats in and out. The
    wrist centre's distance from z' (rho of (17)) is computed from q unless the caller
    has it already (the IK does).
    """
    c1, c2, c3, c4, c5, c6, c7 = limits.center
    h1, h2, h3, h4, h5, h6, h7 = limits.inv_half_range
    L2, L3, d23, theta = geom.L2, geom.L3, geom.d23, geom.theta
    inv_reach = 1.0 / geom.reach_m
    # (23): 1 - (q3 + theta) / (q3_lim + theta), with the limit on the side of the bend
    inv_lo, inv_hi = 1.0 / (limits.lower[2] + theta), 1.0 / (limits.upper[2] + theta)
    ndarray, cos, sin = np.ndarray, math.cos, math.sin

    def values(
        q: Sequence[float], q7: float | None, wrist_radius_m: float | None = None
    ) -> tuple[float, float, float, float]:
        if type(q) is ndarray:
            q = q.tolist()  # numpy scalars are several times slower in scalar arithmetic
        q1, q2, q3, q4, q5, q6 = q
        j1 = max(
            abs(q1 - c1) * h1,
            abs(q2 - c2) * h2,
            abs(q3 - c3) * h3,
            abs(q4 - c4) * h4,
            abs(q5 - c5) * h5,
            abs(q6 - c6) * h6,
        )
        if q7 is not None:
            j7 = abs(q7 - c7) * h7
            if j7 > j1:
                j1 = j7
        if wrist_radius_m is None:
            q23 = q2 + q3
            wrist_radius_m = abs(L2 * cos(q2) - d23 * sin(q23) + L3 * cos(q23))
        bend = q3 + theta
        j4 = 1.0 - bend * (inv_lo if bend <= 0.0 else inv_hi)
        return (j1, 1.0 - wrist_radius_m * inv_reach, 1.0 - abs(q5) / _PI, j4)

    return values


_FUNCTIONS: dict[tuple[int, int], tuple[ArmGeometry, JointLimits, Callable]] = {}


def indicator_values(
    geom: ArmGeometry, limits: JointLimits, q: Sequence[float], q7: float | None
) -> tuple[float, float, float, float]:
    """(J1, J2, J3, J4) as plain floats; see :func:`indicator_function` for many calls."""
    key = (id(geom), id(limits))
    hit = _FUNCTIONS.get(key)
    # The entry holds geom and limits, so their ids cannot be reused while it lives.
    if hit is None or hit[0] is not geom or hit[1] is not limits:
        if len(_FUNCTIONS) >= 64:
            _FUNCTIONS.clear()
        hit = _FUNCTIONS[key] = (geom, limits, indicator_function(geom, limits))
    return hit[2](q, q7)


def indicators(
    geom: ArmGeometry, limits: JointLimits, q: Sequence[float], q7: float | None
) -> Indicators:
    """J1..J4 at joint angles q1..q6 [rad] and the redundant q7 [m] (None: not in J1)."""
    return Indicators(*indicator_values(geom, limits, q, q7))


def indicators_batch(
    geom: ArmGeometry, limits: JointLimits, q: np.ndarray, q7: np.ndarray | None
) -> np.ndarray:
    """J1..J4 of N poses: q (N, 6) [rad], q7 (N,) [m] or None; returns (N, 4)."""
    q = np.asarray(q, dtype=float)
    center = np.asarray(limits.center)
    half = np.asarray(limits.half_range)
    j1 = np.max(np.abs(q - center[:6]) / half[:6], axis=1)
    if q7 is not None:
        j1 = np.maximum(j1, np.abs(np.asarray(q7, dtype=float) - center[6]) / half[6])
    q2, q3 = q[:, 1], q[:, 2]
    q23 = q2 + q3
    rho = np.abs(geom.L2 * np.cos(q2) - geom.d23 * np.sin(q23) + geom.L3 * np.cos(q23))
    bend = q3 + geom.theta
    lim = np.where(bend <= 0.0, limits.lower[2], limits.upper[2])
    return np.stack(
        [
            j1,
            1.0 - rho / geom.reach_m,
            1.0 - np.abs(q[:, 4]) / _PI,
            1.0 - bend / (lim + geom.theta),
        ],
        axis=1,
    )
