"""DC-motor drives of the seven coordinates (SPEC section 6) and their controllers.

Each coordinate (q1..q6 revolute, q7 the rail or conveyor) is driven by a DC motor with
independent excitation through a gearbox: with n the transmission (motor radians per
joint radian, i_p; for q7 i_p / r_t, motor radians per metre),

    L di/dt = K_y U - R i - K_w n dq/dt,      joint torque (or force) n K_M i,

and the rotor's inertia J_E acts on the joint as J_E n^2. Friction at the joint is
viscous plus Coulomb (smoothed over 1 mrad/s). The arithmetic is compiled
(:mod:`twin.sim.drive_core`); this class holds the drives' data and state for it.

The controllers (named in every run's report) share the position loop, PD and integral
on the position error, ``qdd_cmd = qdd_ref + 2 zeta w (qd_ref - qd) + w^2 (q_ref - q) +
k_i integral``, and the voltage from the drive's inverse motor model (resistance,
inductance over one period, back EMF), limited to the supply. They differ in the torque
asked for that acceleration:

- ``pid_dob`` (the default, the paper's "PID loops and a compensation of the
  interactions"): each drive alone, with what a real drive has: its motor's data, its
  nominal inertia J_n = (J_E + J_nom) n^2, its measured position, speed and current. A
  disturbance observer estimates the load torque the drive sees, everything that is not
  J_n qdd (gravity, the other joints' coupling, friction, the inertia J_n does not
  cover), through a first-order low-pass of bandwidth g: d = LPF(n K_M i - J_n qdd), and
  the drive asks for J_n qdd_cmd + d.
- ``computed_torque``: through the joint-space model the twin is told (mass matrix with
  the rotor inertias, gravity and Coriolis, nominal friction): exact only when the twin's
  bodies are what it is told, which ``[twin.mismatch]`` makes false.

The plant side of each drive (its currents, its friction) uses the plant's own numbers
(:attr:`Drives.plant`), which a mismatch draw moves away from the controller's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from twin.files.drives import DriveSettings
from twin.sim import drive_core as core

__all__ = ["CONTROLLER_NAME", "CONTROLLER_NAMES", "Q7_PI_NAME", "DriveSettings", "Drives"]

CONTROLLER_NAMES = {
    "pid_dob": "per-joint PID + disturbance observer on the drive's own motor model "
    "(no arm model), inverse motor model, supply-limited",
    "computed_torque": "computed-torque PD + integral through the twin's nominal arm model, "
    "inverse motor model, supply-limited",
}
CONTROLLER_NAME = CONTROLLER_NAMES["pid_dob"]
Q7_PI_NAME = "q7: PI on the position error, U7 = kp e7 + kI integral(e7)"


class Drives:
    """State (currents, integrals) and one-period update of the seven drives, through
    the compiled core (:mod:`twin.sim.drive_core`).

    Args:
        settings: The drive data the controllers are given.
        dt_s: The physics period [s]; the electrical equation is integrated exactly
            over it for a constant voltage and joint speed.
        plant: The drives as they are (their resistance and friction), when they differ
            from ``settings`` (a mismatch draw); None: as told.

    The state is :attr:`X` (``current_A``, ``voltage_V``, ``disturbance`` are its rows,
    views that the core updates in place) and :attr:`F`.
    """

    def __init__(
        self, settings: DriveSettings, dt_s: float, plant: DriveSettings | None = None
    ) -> None:
        s = settings
        self.settings = s
        self.plant = p = plant or settings
        self.dt_s = dt_s
        n = s.transmission
        self.reflected = s.reflected_inertia
        self.needs_model = s.controller == "computed_torque"
        self.W = np.zeros(core.N_WORK)
        """P, S, X and F in one array (:func:`twin.sim.drive_core.work_views`)."""
        P, S, self.X, self.F = core.work_views(self.W)
        P[core.P_OMEGA] = s.omega_rad_s
        P[core.P_R] = s.R_ohm
        P[core.P_DECAY] = [math.exp(-r * dt_s / lh) for r, lh in zip(s.R_ohm, s.L_H, strict=True)]
        P[core.P_EMF] = [ni * kw for ni, kw in zip(n, s.K_w_Vs_rad, strict=True)]
        P[core.P_KT] = [ni * km for ni, km in zip(n, s.K_M_Nm_A, strict=True)]
        P[core.P_JN] = s.nominal_inertia
        P[core.P_REFL] = s.reflected_inertia
        P[core.P_VISC], P[core.P_COUL] = s.viscous, s.coulomb
        P[core.P_PLANT_R] = p.R_ohm
        P[core.P_PLANT_DECAY] = [
            math.exp(-r * dt_s / lh) for r, lh in zip(p.R_ohm, p.L_H, strict=True)
        ]
        P[core.P_PLANT_VISC], P[core.P_PLANT_COUL] = p.viscous, p.coulomb
        S[core.S_ZETA], S[core.S_KI], S[core.S_DT] = s.zeta, s.ki_per_s3, dt_s
        S[core.S_LIM], S[core.S_KY], S[core.S_PLANT_KY] = s.supply_V, s.amp_gain, p.amp_gain
        S[core.S_OBS_G] = s.observer_rad_s
        S[core.S_OBS_DECAY] = math.exp(-s.observer_rad_s * dt_s)
        if s.q7_pi is not None:
            S[core.S_Q7_PI] = 1.0
            S[core.S_KP7], S[core.S_KI7] = s.q7_pi
        S[core.S_MODEL] = 1.0 if self.needs_model else 0.0
        self.P, self.S = P, S
        self._none = np.zeros((7, 7)), np.zeros(7)  # the model pid_dob is not given

    @property
    def current_A(self) -> np.ndarray:
        """The motors' currents [A] (a view of the state)."""
        return self.X[core.X_CURRENT]

    @property
    def voltage_V(self) -> np.ndarray:
        """The voltages set for the coming period [V] (a view of the state)."""
        return self.X[core.X_VOLTAGE]

    @property
    def disturbance(self) -> np.ndarray:
        """The observers' load estimates [N m; N for q7] (a view of the state)."""
        return self.X[core.X_DISTURBANCE]

    @property
    def saturated(self) -> bool:
        """Whether any voltage hit the supply in the last :meth:`control`."""
        return bool(self.F[core.F_SATURATED])

    def reset(self) -> None:
        self.X[:] = 0.0
        self.F[:] = 0.0

    def override_voltage(self, joint: int, volts: float) -> None:
        """Drive one coordinate (0-based) open loop for the coming period; the others keep
        what :meth:`control` set."""
        lim = self.settings.supply_V
        self.X[core.X_VOLTAGE, joint] = min(max(volts, -lim), lim)

    def control(
        self,
        q_ref: Sequence[float],
        qd_ref: Sequence[float],
        qdd_ref: Sequence[float],
        q: Sequence[float],
        qd: Sequence[float],
        M: np.ndarray | None = None,
        h: Sequence[float] | None = None,
    ) -> None:
        """Set the seven voltages for the coming period.

        Args:
            q_ref, qd_ref, qdd_ref: References and their derivatives.
            q, qd: Measured positions and speeds.
            M: For ``computed_torque`` only: the joint-space mass matrix of the links as
                the controller is told (7 x 7, q1..q7; the rotor inertias are added here).
            h: For ``computed_torque`` only: gravity and Coriolis torques at (q, qd), as
                the controller is told.

        Afterwards ``saturated`` says whether any voltage hit the supply.
        """
        if self.needs_model:
            if M is None or h is None:
                raise ValueError("computed_torque needs the arm's model (M, h)")
            M, h = np.asarray(M, dtype=float), _f64(h)
        else:
            M, h = self._none
        core.control_voltages(
            self.P, self.S, self.X, self.F, _f64(q_ref), _f64(qd_ref), _f64(qdd_ref),
            _f64(q), _f64(qd), M, h,
        )  # fmt: skip

    def link_torques(self, qd: Sequence[float], M: np.ndarray, h: Sequence[float]) -> np.ndarray:
        """Advance the currents one period; the torques (forces) PyBullet's links get
        (:func:`twin.sim.drive_core.link_torques`; ``M``, ``h``: the plant's model)."""
        return core.link_torques(self.P, self.S, self.X, _f64(qd), M, _f64(h))


def _f64(v: Sequence[float]) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)
