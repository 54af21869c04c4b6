"""The drives' data of a scene (``[drives]``): motors, gearbox, friction and the
position loops' settings of the seven coordinates, checked (the model that uses them:
:mod:`twin.sim.drives`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from control.errors import InputError

__all__ = ["DriveSettings"]


@dataclass(frozen=True)
class DriveSettings:
    """Motor, gearbox, friction and controller data of the seven drives.

    Attributes:
        R_ohm, L_H, K_M_Nm_A, K_w_Vs_rad, J_E_kg_m2: Per drive q1..q7 (SPEC section 6).
        gear_ratio: i_p, the same for all seven.
        amp_gain: K_y of the amplifiers.
        supply_V: The amplifiers' voltage limit [V].
        viscous: Viscous friction at each joint [N m s/rad; N s/m for q7].
        coulomb: Coulomb friction at each joint [N m; N for q7].
        axis_radius_m: Radius of the q7 transmission's output (pinion or drum) [m].
        omega_rad_s: Bandwidth w of each position loop, q1..q7 [rad/s].
        zeta: Damping ratio of the position loops.
        ki_per_s3: Integral gain on the position error [1/s^3].
        q7_pi: (kp [V/m], kI [V/(m s)]) to drive q7 with a plain PI on its position
            error instead, U7 = kp e7 + kI integral(e7) (the paper's conveyor: 10000,
            300); None for the computed torque.
    """

    R_ohm: tuple[float, ...]
    L_H: tuple[float, ...]
    K_M_Nm_A: tuple[float, ...]
    K_w_Vs_rad: tuple[float, ...]
    J_E_kg_m2: tuple[float, ...]
    gear_ratio: float
    amp_gain: float
    supply_V: float
    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    axis_radius_m: float
    omega_rad_s: tuple[float, ...]
    zeta: float
    ki_per_s3: float
    q7_pi: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("R_ohm", "L_H", "K_M_Nm_A", "K_w_Vs_rad", "J_E_kg_m2", "viscous", "coulomb"):
            v = getattr(self, name)
            if len(v) != 7 or any(not math.isfinite(x) or x < 0 for x in v):
                raise InputError(name, f"expected 7 finite non-negative values, got {v}")
        if len(self.omega_rad_s) != 7:
            raise InputError("omega_rad_s", f"expected 7 values, got {self.omega_rad_s}")
        for name in ("R_ohm", "L_H", "K_M_Nm_A", "omega_rad_s"):
            if any(x <= 0 for x in getattr(self, name)):
                raise InputError(name, "expected 7 positive values")
        for name in ("gear_ratio", "amp_gain", "supply_V", "axis_radius_m"):
            if not getattr(self, name) > 0:
                raise InputError(name, f"expected a positive value, got {getattr(self, name)}")

    @property
    def transmission(self) -> tuple[float, ...]:
        """n per drive: motor radians per joint radian (q1..q6) or per metre (q7)."""
        return (self.gear_ratio,) * 6 + (self.gear_ratio / self.axis_radius_m,)

    @property
    def reflected_inertia(self) -> tuple[float, ...]:
        """J_E n^2 per drive [kg m^2; kg for q7]."""
        return tuple(j * n * n for j, n in zip(self.J_E_kg_m2, self.transmission, strict=True))
