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

from control import core
from control.errors import InputError
from control.kinematics import ArmGeometry
from control.limits import JointLimits

__all__ = [
    "Indicators",
    "Thresholds",
    "indicator_function",
    "indicator_values",
    "indicators",
    "indicators_batch",
    "limits_array",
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

    Constants bound once, plain floats out, the compiled formulas
    (:func:`control.core.indicators`). The wrist centre's distance from z' (rho of (17))
    is computed from q unless the caller has it already (the IK does).
    """
    G, LIM = geom.ik_array, limits_array(geom, limits)
    J = np.empty(4)
    asarray, kernel = np.asarray, core.indicators

    def values(
        q: Sequence[float], q7: float | None, wrist_radius_m: float | None = None
    ) -> tuple[float, float, float, float]:
        rho = -1.0 if wrist_radius_m is None else wrist_radius_m
        kernel(G, LIM, asarray(q, dtype=float), 0.0 if q7 is None else q7, q7 is not None, rho, J)
        j1, j2, j3, j4 = J.tolist()
        return (j1, j2, j3, j4)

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
    if q.ndim != 2 or q.shape[1] != 6:
        raise InputError("q", f"expected joint angles of shape (N, 6), got shape {q.shape}")
    J = np.empty((len(q), 4))
    q7a = np.zeros(len(q)) if q7 is None else np.broadcast_to(np.asarray(q7, float), (len(q),))
    core.indicators_many(
        geom.ik_array, limits_array(geom, limits), q, np.ascontiguousarray(q7a), q7 is not None, J
    )
    return J


def limits_array(geom: ArmGeometry, limits: JointLimits) -> np.ndarray:
    """``LIM`` of :mod:`control.core`: the limits' centres, 1 / half ranges, and 1 /
    (q3 limit + theta) on the lower and upper side (3, 7)."""
    LIM = np.zeros((3, 7))
    LIM[0], LIM[1] = limits.center, limits.inv_half_range
    LIM[2, 0] = 1.0 / (limits.lower[2] + geom.theta)
    LIM[2, 1] = 1.0 / (limits.upper[2] + geom.theta)
    return LIM
