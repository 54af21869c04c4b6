"""DC-motor drives of the seven coordinates (SPEC section 6) and their controllers.

Each coordinate (q1..q6 revolute, q7 the rail or conveyor) is driven by a DC motor with
independent excitation through a gearbox: with n the transmission (motor radians per
joint radian, i_p; for q7 i_p / r_t, motor radians per metre),

    L di/dt = K_y U - R i - K_w n dq/dt,      joint torque (or force) n K_M i,

and the rotor's inertia J_E acts on the joint as J_E n^2. Friction at the joint is
viscous plus Coulomb (smoothed over 1 mrad/s). Everything is plain Python over seven
values: at seven elements that is several times faster than numpy.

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

from twin.files.drives import DriveSettings

__all__ = ["CONTROLLER_NAME", "CONTROLLER_NAMES", "Q7_PI_NAME", "DriveSettings", "Drives"]

CONTROLLER_NAMES = {
    "pid_dob": "per-joint PID + disturbance observer on the drive's own motor model "
    "(no arm model), inverse motor model, supply-limited",
    "computed_torque": "computed-torque PD + integral through the twin's nominal arm model, "
    "inverse motor model, supply-limited",
}
CONTROLLER_NAME = CONTROLLER_NAMES["pid_dob"]
Q7_PI_NAME = "q7: PI on the position error, U7 = kp e7 + kI integral(e7)"

_COULOMB_SMOOTH = 1e-3  # [rad/s] or [m/s]: width of the tanh that smooths Coulomb friction


class Drives:
    """State (currents, integrals) and one-period update of the seven drives.

    Args:
        settings: The drive data the controllers are given.
        dt_s: The physics period [s]; the electrical equation is integrated exactly
            over it for a constant voltage and joint speed.
        plant: The drives as they are (their resistance and friction), when they differ
            from ``settings`` (a mismatch draw); None: as told.
    """

    def __init__(
        self, settings: DriveSettings, dt_s: float, plant: DriveSettings | None = None
    ) -> None:
        s = settings
        self.settings = s
        self.plant = p = plant or settings
        self.dt_s = dt_s
        n = s.transmission
        self.torque_per_A = tuple(ni * km for ni, km in zip(n, s.K_M_Nm_A, strict=True))
        self.emf_per_speed = tuple(ni * kw for ni, kw in zip(n, s.K_w_Vs_rad, strict=True))
        self.reflected = s.reflected_inertia
        self.needs_model = s.controller == "computed_torque"
        self._decay = tuple(math.exp(-r * dt_s / lh) for r, lh in zip(s.R_ohm, s.L_H, strict=True))
        self._plant_decay = tuple(
            math.exp(-r * dt_s / lh) for r, lh in zip(p.R_ohm, p.L_H, strict=True)
        )
        self._J_n = s.nominal_inertia
        g = s.observer_rad_s
        self._obs_decay = math.exp(-g * dt_s)
        self.current_A = [0.0] * 7
        self.voltage_V = [0.0] * 7
        self._integral = [0.0] * 7
        self._observer = [0.0] * 7  # x = d + g J_n qd of each drive's observer
        self.disturbance = [0.0] * 7  # the observers' load estimates [N m; N for q7]
        self.saturated = False
        self._started = False

    def reset(self) -> None:
        self.current_A = [0.0] * 7
        self.voltage_V = [0.0] * 7
        self._integral = [0.0] * 7
        self._observer = [0.0] * 7
        self.disturbance = [0.0] * 7
        self.saturated = False
        self._started = False

    def friction(self, qd: Sequence[float]) -> list[float]:
        """Friction torque (force) opposing the joint speeds, as the controller is told."""
        return _friction(self.settings, qd)

    def plant_friction(self, qd: Sequence[float]) -> list[float]:
        """Friction torque (force) opposing the joint speeds, as it is."""
        return _friction(self.plant, qd)

    def advance_currents(self, qd: Sequence[float]) -> list[float]:
        """Integrate L di/dt = K_y U - R i - K_w n qd over one period (the plant's
        resistance); returns the motor torques (forces) n K_M i at its end."""
        p = self.plant
        ky = p.amp_gain
        out = []
        for j in range(7):
            d = self._plant_decay[j]
            i_inf = (ky * self.voltage_V[j] - self.emf_per_speed[j] * qd[j]) / p.R_ohm[j]
            i = self.current_A[j] * d + (1.0 - d) * i_inf
            self.current_A[j] = i
            out.append(self.torque_per_A[j] * i)
        return out

    def set_voltages(self, volts: Sequence[float]) -> None:
        """Open-loop voltages (before the amplifiers' gain), limited to the supply."""
        lim = self.settings.supply_V
        self.voltage_V = [min(max(v, -lim), lim) for v in volts]

    def override_voltage(self, joint: int, volts: float) -> None:
        """Drive one coordinate (0-based) open loop for the coming period; the others keep
        what :meth:`control` set."""
        lim = self.settings.supply_V
        self.voltage_V[joint] = min(max(volts, -lim), lim)

    def control(
        self,
        q_ref: Sequence[float],
        qd_ref: Sequence[float],
        qdd_ref: Sequence[float],
        q: Sequence[float],
        qd: Sequence[float],
        inertia_times: object = None,
        bias: Sequence[float] | None = None,
    ) -> None:
        """Set the seven voltages for the coming period.

        Args:
            q_ref, qd_ref, qdd_ref: References and their derivatives.
            q, qd: Measured positions and speeds.
            inertia_times: For ``computed_torque`` only: ``f(acc) -> M acc`` with M the
                joint-space mass matrix of the links as the controller is told (rotor
                inertias are added here).
            bias: For ``computed_torque`` only: gravity and Coriolis torques h at (q, qd),
                as the controller is told.

        Afterwards ``saturated`` says whether any voltage hit the supply.
        """
        s = self.settings
        z, ki, dt, lim = s.zeta, s.ki_per_s3, self.dt_s, s.supply_V
        integral, volts_now = self._integral, self.voltage_V
        acc = []
        for j in range(7):
            w = s.omega_rad_s[j]
            e = q_ref[j] - q[j]
            if -lim < volts_now[j] < lim:  # no integration while saturated (anti-windup)
                integral[j] += e * dt
            acc.append(
                qdd_ref[j] + 2.0 * z * w * (qd_ref[j] - qd[j]) + w * w * e + ki * integral[j]
            )
        kt, cur = self.torque_per_A, self.current_A
        if self.needs_model:
            if inertia_times is None or bias is None:
                raise ValueError("computed_torque needs the arm's model (inertia_times, bias)")
            link_torque = inertia_times(acc)
            fric, refl = self.friction(qd), self.reflected
            torque = [link_torque[j] + refl[j] * acc[j] + bias[j] + fric[j] for j in range(7)]
        else:
            torque = self._observe(acc, qd)
        R, decay, ky, emf = s.R_ohm, self._decay, s.amp_gain, self.emf_per_speed
        volts = []
        saturated = False
        for j in range(7):
            i_cmd = torque[j] / kt[j]
            # The voltage whose exact RL response over one period ends at i_cmd.
            d = decay[j]
            u = (R[j] * (i_cmd - d * cur[j]) / (1.0 - d) + emf[j] * qd[j]) / ky
            if u > lim:
                u, saturated = lim, True
            elif u < -lim:
                u, saturated = -lim, True
            volts.append(u)
        if s.q7_pi is not None:
            # The paper's conveyor controller, U7 = kp e7 + kI integral(e7), in place of
            # the computed torque: its acceleration is no longer the commanded one.
            kp7, ki7 = s.q7_pi
            u = kp7 * (q_ref[6] - q[6]) + ki7 * integral[6]
            volts[6] = min(max(u, -lim), lim)
            saturated = saturated or abs(u) >= lim
        self.voltage_V = volts
        self.saturated = saturated

    def _observe(self, acc: list[float], qd: Sequence[float]) -> list[float]:
        """The disturbance observers' update from each drive's measured current and speed,
        and the torques J_n acc + d they ask for.

        With p = J_n qd and x = d + g p, the low-pass d = g / (s + g) (tau_m - s p)
        is dx/dt = g (tau_m + g p - x), integrated exactly over the period for a
        constant input; a drive starts with d = 0 (it knows no load yet)."""
        g, e = self.settings.observer_rad_s, self._obs_decay
        Jn, kt, x, d = self._J_n, self.torque_per_A, self._observer, self.disturbance
        if not self._started:
            for j in range(7):
                x[j] = g * Jn[j] * qd[j]
            self._started = True
        out = []
        for j in range(7):
            p = Jn[j] * qd[j]
            x[j] = x[j] * e + (1.0 - e) * (kt[j] * self.current_A[j] + g * p)
            d[j] = x[j] - g * p
            out.append(Jn[j] * acc[j] + d[j])
        return out


def _friction(s: DriveSettings, qd: Sequence[float]) -> list[float]:
    return [
        b * v + c * math.tanh(v / _COULOMB_SMOOTH)
        for b, c, v in zip(s.viscous, s.coulomb, qd, strict=True)
    ]
