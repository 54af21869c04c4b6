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

from control import core, ik_core
from control.errors import InputError
from control.indicators import Thresholds, limits_array
from control.kinematics import ArmGeometry, _raise, check_config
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
        q7_lead_s: The arm's pose is solved at the q7 predicted this long after the
            measurement (the measured q7 plus the relay's last velocity reference times
            this: SPEC section 5's reference at the q7 of when the arm executes it);
            0: at the measured q7.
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
        q7_lead_s: float = 0.0,
    ) -> None:
        if not dq7_m > 0:
            raise InputError("dq7_m", f"expected a positive offset, got {dq7_m}")
        if not dt_s > 0:
            raise InputError("dt_s", f"expected a positive period, got {dt_s}")
        if not q7_lead_s >= 0:
            raise InputError("q7_lead_s", f"expected a lead >= 0 s, got {q7_lead_s}")
        self.geom = geom
        self.limits = limits
        self.thresholds = thresholds.as_tuple()
        self.config = check_config(config)
        self.axis = axis
        self.relay = relay
        self.dq7_m = dq7_m
        self.dt_s = dt_s
        self.hold_q7 = hold_q7
        self.q7_lead_s = q7_lead_s
        # the compiled core's data (control.core.cycle_step), one array (cycle_views)
        self._W = np.zeros(core.N_CW)
        # (prev: the last q1..q6, and [6]: whether there is one)
        G, LIM, T, frame, cfg, self._prev, self._res = core.cycle_views(self._W)
        G[:] = geom.ik_array
        LIM[:] = limits_array(geom, limits)
        T[:] = [*self.thresholds, relay.deadband, limits.lower[6], limits.upper[6]]
        frame[:3] = np.asarray(axis.R_base_path, dtype=float)
        frame[3] = np.asarray(axis.p_base_path_m, dtype=float)
        frame[4] = axis.sign * np.asarray(axis.direction, dtype=float)
        k1, k2, k3 = self.config
        cfg[:] = [k1, k2, k3, dq7_m, dt_s, float(hold_q7), relay.v7_m_s]

    def step(self, ref: PathSample, q7_measured_m: float, q7_ref_m: float) -> CycleOutput:
        """One period (:func:`control.core.cycle_step`).

        Args:
            ref: The PD's reference in the path frame.
            q7_measured_m: q7 from the sensor [m].
            q7_ref_m: The current q7 reference [m], integrated further here.

        Raises:
            ShoulderSingularityError, WristSingularityError: the first period's pose is
                singular (no earlier solve to keep q1 or q4 from).
        """
        q7_arm = self.q7_for_arm(q7_measured_m)
        core.cycle_step_at(self._W, ref.r + ref.a + ref.b, self.relay.state, q7_arm, q7_ref_m)
        return self.output(self._res.tolist(), q7_ref_m)

    def q7_for_arm(self, q7_measured_m: float) -> float:
        """The q7 the arm's pose is solved at: the measured one, ahead by the lead at the
        relay's last velocity reference (the commanded one, in the planned case too)."""
        if self.q7_lead_s == 0.0 or self.hold_q7:
            return q7_measured_m
        return q7_measured_m + self.q7_lead_s * float(self.relay.state[core.RS_V])

    def kernel_data(self) -> tuple[np.ndarray, np.ndarray]:
        """The arrays :func:`control.core.cycle_step` takes besides the reference and the
        two q7: the workspace (its slots in ``W[core.CW_RES:]``) and the relay's state
        (the same arrays for the cycle's life: a caller may keep them)."""
        return self._W, self.relay.state

    def last_slots(self) -> list[float]:
        """The last period's ``res`` (:data:`control.core.N_CYCLE`,)."""
        return self._res.tolist()

    def output(self, res: list[float], q7_ref_m: float) -> CycleOutput:
        """The period's output from ``cycle_step``'s slots (``q7_ref_m``: the reference it
        was given).

        Raises:
            ShoulderSingularityError, WristSingularityError: the first period's pose is
                singular (no earlier solve to keep q1 or q4 from).
        """
        r_base = (res[19], res[20], res[21])
        flags = int(res[22])
        if flags & ik_core.NO_POSE:
            # as the formulas meet them: the shoulder, the reach (the boundary), the wrist
            if flags & ik_core.SHOULDER or not flags & ik_core.UNREACHABLE:
                err = np.zeros(ik_core.N_SOLVE)
                err[ik_core.O_ERR] = res[core.C_ERR]
                _raise(flags & ~ik_core.UNREACHABLE, err, self.geom)
            return CycleOutput(
                None, (0.0, 0.0, 0.0, 0.0), None, math.inf, math.inf, False, 0.0, q7_ref_m, r_base
            )
        q = (res[0], res[1], res[2], res[3], res[4], res[5])
        J = (res[6], res[7], res[8], res[9])
        J_plus = None
        if not self.hold_q7 and not int(res[23]) & ik_core.UNREACHABLE:
            J_plus = (res[10], res[11], res[12], res[13])
        return CycleOutput(q, J, J_plus, res[14], res[15], res[16] > 0.5, res[17], res[18], r_base)
