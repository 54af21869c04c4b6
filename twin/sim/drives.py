"""DC-motor drives of the seven coordinates (SPEC section 6) and their controllers.

Each coordinate (q1..q6 revolute, q7 the rail or conveyor) is driven by a DC motor with
independent excitation through a gearbox: with n the transmission (motor radians per
joint radian, i_p; for q7 i_p / r_t, motor radians per metre),

    L di/dt = K_y U - R i - K_w n dq/dt,      joint torque (or force) n K_M i,

and the rotor's inertia J_E acts on the joint as J_E n^2. Friction at the joint is
viscous plus Coulomb (smoothed over 1 mrad/s). Everything is plain Python over seven
values: at seven elements that is several times faster than numpy.

The controller (named in every run's report): computed torque with PD and integral on
the position error, ``qdd_cmd = qdd_ref + 2 zeta w (qd_ref - qd) + w^2 (q_ref - q) +
k_i integral``, the torque through the twin's own joint-space model (mass matrix with
the rotor inertias, gravity and Coriolis, friction), and the voltage from the inverse
motor model (resistance, inductance over one period, back EMF), limited to the supply.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from twin.files.drives import DriveSettings

__all__ = ["CONTROLLER_NAME", "Q7_PI_NAME", "DriveSettings", "Drives"]

CONTROLLER_NAME = "computed-torque PD + integral, inverse motor model, supply-limited"
Q7_PI_NAME = "q7: PI on the position error, U7 = kp e7 + kI integral(e7)"

_COULOMB_SMOOTH = 1e-3  # [rad/s] or [m/s]: width of the tanh that smooths Coulomb friction


class Drives:
    """State (currents, integrals) and one-period update of the seven drives.

    Args:
        settings: The drive data.
        dt_s: The physics period [s]; the electrical equation is integrated exactly
            over it for a constant voltage and joint speed.
    """

    def __init__(self, settings: DriveSettings, dt_s: float) -> None:
        s = settings
        self.settings = s
        self.dt_s = dt_s
        n = s.transmission
        self.torque_per_A = tuple(ni * km for ni, km in zip(n, s.K_M_Nm_A, strict=True))
        self.emf_per_speed = tuple(ni * kw for ni, kw in zip(n, s.K_w_Vs_rad, strict=True))
        self.reflected = s.reflected_inertia
        self._decay = tuple(math.exp(-r * dt_s / lh) for r, lh in zip(s.R_ohm, s.L_H, strict=True))
        self.current_A = [0.0] * 7
        self.voltage_V = [0.0] * 7
        self._integral = [0.0] * 7
        self.commanded_acc: list[float] | None = None
        self.saturated = False
        self.last_friction: list[float] = [0.0] * 7

    def reset(self) -> None:
        self.current_A = [0.0] * 7
        self.voltage_V = [0.0] * 7
        self._integral = [0.0] * 7
        self.commanded_acc = None
        self.saturated = False

    def friction(self, qd: Sequence[float]) -> list[float]:
        """Friction torque (force) opposing the joint speeds."""
        s = self.settings
        return [
            b * v + c * math.tanh(v / _COULOMB_SMOOTH)
            for b, c, v in zip(s.viscous, s.coulomb, qd, strict=True)
        ]

    def advance_currents(self, qd: Sequence[float]) -> list[float]:
        """Integrate L di/dt = K_y U - R i - K_w n qd over one period; returns the motor
        torques (forces) n K_M i at its end."""
        s = self.settings
        ky = s.amp_gain
        out = []
        for j in range(7):
            d = self._decay[j]
            i_inf = (ky * self.voltage_V[j] - self.emf_per_speed[j] * qd[j]) / s.R_ohm[j]
            i = self.current_A[j] * d + (1.0 - d) * i_inf
            self.current_A[j] = i
            out.append(self.torque_per_A[j] * i)
        return out

    def set_voltages(self, volts: Sequence[float]) -> None:
        """Open-loop voltages (before the amplifiers' gain), limited to the supply."""
        lim = self.settings.supply_V
        self.voltage_V = [min(max(v, -lim), lim) for v in volts]
        self.commanded_acc = None

    def override_voltage(self, joint: int, volts: float) -> None:
        """Drive one coordinate (0-based) open loop for the coming period; the others keep
        what :meth:`control` set. The commanded accelerations no longer hold."""
        lim = self.settings.supply_V
        self.voltage_V[joint] = min(max(volts, -lim), lim)
        self.commanded_acc = None

    def control(
        self,
        q_ref: Sequence[float],
        qd_ref: Sequence[float],
        qdd_ref: Sequence[float],
        q: Sequence[float],
        qd: Sequence[float],
        inertia_times: object,
        bias: Sequence[float],
    ) -> None:
        """Set the seven voltages for the coming period.

        Args:
            q_ref, qd_ref, qdd_ref: References and their derivatives.
            q, qd: Measured positions and speeds.
            inertia_times: ``f(acc) -> M acc`` with M the joint-space mass matrix of
                the links (rotor inertias are added here).
            bias: Gravity and Coriolis torques h at (q, qd).

        Afterwards ``commanded_acc`` holds the accelerations asked for (None when q7 runs
        on the PI, whose acceleration is not commanded) and ``saturated`` says whether any
        voltage hit the supply (then they are not reached exactly).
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
        link_torque = inertia_times(acc)
        fric = self.last_friction = self.friction(qd)
        R, decay, ky = s.R_ohm, self._decay, s.amp_gain
        refl, kt, emf, cur = self.reflected, self.torque_per_A, self.emf_per_speed, self.current_A
        volts = []
        saturated = False
        for j in range(7):
            tau = link_torque[j] + refl[j] * acc[j] + bias[j] + fric[j]
            i_cmd = tau / kt[j]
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
        # Under the PI, q7's acceleration is not the commanded one: no accelerations to
        # trust, so the step solves the dynamics.
        self.commanded_acc = acc if s.q7_pi is None else None
        self.saturated = saturated
