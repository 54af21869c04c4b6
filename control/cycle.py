"""The reference signal generating system, one control period at a time (SPEC section 5).

Each period, with q7s the *measured* redundant coordinate:

1. the PD's reference (r, a, b in the path frame) goes to the base frame at q7s and at
   q7s + dq7 (SPEC section 2: r' = R r + p + s q7 c);
2. two IK solves at the fixed configuration K;
3. J1..J4 for both, margins m and m+ against per-indicator thresholds;
4. switch and relay give the q7 velocity; the q7 reference integrates it inside its
   limits. The arm references are always the solve at the measured q7.

An unreachable pose at the measured q7 is the workspace boundary: the emergency stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from control.errors import InputError, UnreachableError
from control.indicators import Thresholds, indicator_function
from control.kinematics import ArmGeometry, _solve, check_config
from control.limits import JointLimits
from control.path import PathSample
from control.relay import Relay

__all__ = ["AxisScheme", "ControlCycle", "CycleOutput"]


@dataclass(frozen=True)
class AxisScheme:
    """How q7 moves the target in the base frame: r' = R_base_path r + p_base_path + s q7 c.

    Attributes:
        kind: "rail" (the base rides along c, s = -1) or "conveyor" (the part rides, s = +1).
        direction: Unit vector c in the base frame.
        R_base_path: Rotation of the path frame in the base frame at q7 = 0, (3, 3).
        p_base_path_m: Origin of the path frame in the base frame at q7 = 0 [m], (3,).
    """

    kind: str
    direction: tuple[float, float, float]
    R_base_path: tuple[tuple[float, float, float], ...]
    p_base_path_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        if self.kind not in ("rail", "conveyor"):
            raise InputError("scheme", f"expected 'rail' or 'conveyor', got {self.kind!r}")
        c = np.asarray(self.direction, dtype=float)
        if c.shape != (3,) or abs(np.linalg.norm(c) - 1) > 1e-9:
            raise InputError("direction", f"expected a unit vector, got {self.direction}")
        R = np.asarray(self.R_base_path, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
            raise InputError("R_base_path", "expected a rotation matrix")

    @property
    def sign(self) -> float:
        return -1.0 if self.kind == "rail" else 1.0

    def to_base(self, r: np.ndarray, q7_m: float) -> np.ndarray:
        """Points in the path frame (..., 3) to the base frame at q7 [m]."""
        R = np.asarray(self.R_base_path)
        return (
            np.asarray(r) @ R.T
            + np.asarray(self.p_base_path_m)
            + (self.sign * q7_m * np.asarray(self.direction))
        )

    def rotate(self, v: np.ndarray) -> np.ndarray:
        """Directions in the path frame (..., 3) to the base frame."""
        return np.asarray(v) @ np.asarray(self.R_base_path).T

    def to_path(self, r_base: np.ndarray, q7_m: float) -> np.ndarray:
        """Points in the base frame at q7 (..., 3) to the path frame [m]: the inverse of
        :meth:`to_base`, R^T (r' - p - s q7 c)."""
        shift = np.asarray(self.p_base_path_m) + self.sign * q7_m * np.asarray(self.direction)
        return (np.asarray(r_base) - shift) @ np.asarray(self.R_base_path)

    def rotate_to_path(self, v_base: np.ndarray) -> np.ndarray:
        """Directions in the base frame (..., 3) to the path frame."""
        return np.asarray(v_base) @ np.asarray(self.R_base_path)


class CycleOutput(NamedTuple):
    """One period of the cycle.

    Attributes:
        q: Arm references q1..q6 [rad] at the measured q7; None at the boundary (stop).
        J: (J1..J4) of q (NaN-free; zeros when q is None).
        J_plus: (J1..J4) at q7 + dq7, None where that pose is unreachable.
        margin, margin_plus: m and m+ (m+ = inf where unreachable).
        switch_on: The q7 drive connected.
        q7_velocity_m_s: q7 velocity reference [m/s].
        q7_ref_m: q7 reference for the next period [m].
        r_base: Reference TCP in the base frame at the measured q7 [m].
    """

    q: tuple[float, ...] | None
    J: tuple[float, float, float, float]
    J_plus: tuple[float, float, float, float] | None
    margin: float
    margin_plus: float
    switch_on: bool
    q7_velocity_m_s: float
    q7_ref_m: float
    r_base: tuple[float, float, float]


class ControlCycle:
    """SPEC section 5 with the relay of :class:`control.relay.Relay`.

    Args:
        geom: Link lengths.
        limits: Limits of q1..q7 (q7 counts in J1 and bounds the q7 reference).
        thresholds: J_ith per indicator.
        config: K, fixed for the run.
        axis: The redundant axis scheme.
        relay: The switch and relay.
        dq7_m: Block G's offset of the second solve [m], > 0.
        dt_s: Control period [s].
        hold_q7: The baseline: q7 is never moved (relay disconnected).
    """

    def __init__(
        self,
        geom: ArmGeometry,
        limits: JointLimits,
        thresholds: Thresholds,
        config: tuple[int, int, int],
        axis: AxisScheme,
        relay: Relay,
        dq7_m: float,
        dt_s: float,
        hold_q7: bool = False,
    ) -> None:
        if not dq7_m > 0:
            raise InputError("dq7_m", f"expected a positive offset, got {dq7_m}")
        if not dt_s > 0:
            raise InputError("dt_s", f"expected a positive period, got {dt_s}")
        self.geom = geom
        self.limits = limits
        self.thresholds = thresholds.as_tuple()
        self.config = check_config(config)
        self.axis = axis
        self.relay = relay
        self.dq7_m = dq7_m
        self.dt_s = dt_s
        self.hold_q7 = hold_q7
        self._R = tuple(tuple(float(x) for x in row) for row in axis.R_base_path)
        self._p = tuple(float(x) for x in axis.p_base_path_m)
        self._c = tuple(axis.sign * float(x) for x in axis.direction)
        self._q_prev: tuple[float, ...] | None = None
        self._indicators = indicator_function(geom, limits)
        self._q7_range = (limits.lower[6], limits.upper[6])

    def step(self, ref: PathSample, q7_measured_m: float, q7_ref_m: float) -> CycleOutput:
        """One period.

        Args:
            ref: The PD's reference in the path frame.
            q7_measured_m: q7 from the sensor [m].
            q7_ref_m: The current q7 reference [m], integrated further here.
        """
        (R0, R1, R2), (px, py, pz), (cx, cy, cz) = self._R, self._p, self._c
        rx, ry, rz = ref.r
        ax_, ay_, az_ = ref.a
        bx_, by_, bz_ = ref.b
        # Path frame to base frame at q7 = 0.
        x0 = R0[0] * rx + R0[1] * ry + R0[2] * rz + px
        y0 = R1[0] * rx + R1[1] * ry + R1[2] * rz + py
        z0 = R2[0] * rx + R2[1] * ry + R2[2] * rz + pz
        ax = R0[0] * ax_ + R0[1] * ay_ + R0[2] * az_
        ay = R1[0] * ax_ + R1[1] * ay_ + R1[2] * az_
        az = R2[0] * ax_ + R2[1] * ay_ + R2[2] * az_
        bx = R0[0] * bx_ + R0[1] * by_ + R0[2] * bz_
        by = R1[0] * bx_ + R1[1] * by_ + R1[2] * bz_
        bz = R2[0] * bx_ + R2[1] * by_ + R2[2] * bz_
        k1, k2, k3 = self.config
        prev = self._q_prev
        q1p, q4p = (prev[0], prev[3]) if prev is not None else (None, None)
        q7 = q7_measured_m
        r_base = (x0 + q7 * cx, y0 + q7 * cy, z0 + q7 * cz)
        try:
            sol = _solve(self.geom, *r_base, ax, ay, az, bx, by, bz, k1, k2, k3, q1p, q4p)
        except UnreachableError:
            return CycleOutput(
                None, (0.0, 0.0, 0.0, 0.0), None, math.inf, math.inf, False, 0.0, q7_ref_m, r_base
            )
        q = sol[:6]
        self._q_prev = q
        J = self._indicators(q, q7, sol[7])
        t0, t1, t2, t3 = self.thresholds
        margin = max(J[0] - t0, J[1] - t1, J[2] - t2, J[3] - t3)
        if self.hold_q7:
            return CycleOutput(q, J, None, margin, math.inf, False, 0.0, q7_ref_m, r_base)
        q7p = q7 + self.dq7_m
        try:
            sol = _solve(
                self.geom,
                x0 + q7p * cx,
                y0 + q7p * cy,
                z0 + q7p * cz,
                ax,
                ay,
                az,
                bx,
                by,
                bz,
                k1,
                k2,
                k3,
                q[0],
                q[3],
            )
            J_plus = self._indicators(sol[:6], q7p, sol[7])
            margin_plus = max(J_plus[0] - t0, J_plus[1] - t1, J_plus[2] - t2, J_plus[3] - t3)
        except UnreachableError:
            J_plus, margin_plus = None, math.inf
        decision = self.relay.decide(margin, margin_plus)
        lo, hi = self._q7_range
        q7_next = min(max(q7_ref_m + decision.velocity_m_s * self.dt_s, lo), hi)
        return CycleOutput(
            q,
            J,
            J_plus,
            margin,
            margin_plus,
            decision.switch_on,
            decision.velocity_m_s,
            q7_next,
            r_base,
        )
