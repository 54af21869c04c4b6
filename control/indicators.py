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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from control.kinematics import ArmGeometry
from control.limits import JointLimits

__all__ = [
    "Indicators",
    "Thresholds",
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


@dataclass(frozen=True)
class Indicators:
    """Values of J1..J4 at one pose."""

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


def indicator_values(
    geom: ArmGeometry, limits: JointLimits, q: Sequence[float], q7: float | None
) -> tuple[float, float, float, float]:
    """(J1, J2, J3, J4) as plain floats: the control cycle's fast path of :func:`indicators`."""
    center, half = limits.center, limits.half_range
    q1, q2, q3, q4, q5, q6 = q
    j1 = max(
        abs(q1 - center[0]) / half[0],
        abs(q2 - center[1]) / half[1],
        abs(q3 - center[2]) / half[2],
        abs(q4 - center[3]) / half[3],
        abs(q5 - center[4]) / half[4],
        abs(q6 - center[5]) / half[5],
    )
    if q7 is not None:
        j7 = abs(q7 - center[6]) / half[6]
        if j7 > j1:
            j1 = j7
    return (
        j1,
        j2_shoulder(geom, _arm_radius(geom, q2, q3)),
        1.0 - abs(q5) / _PI,
        j4_boundary(geom, q3, limits),
    )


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
