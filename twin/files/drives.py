"""The drives' data of a scene (``[drives]``): motors, gearbox, friction and the
position loops' settings of the seven coordinates, checked (the model that uses them:
:mod:`twin.sim.drives`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from control.errors import InputError

__all__ = ["CONTROLLERS", "DriveSettings", "MismatchDraw", "ModelMismatch"]

CONTROLLERS = ("pid_dob", "computed_torque")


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
            300); None for the joints' controller.
        controller: ``pid_dob`` (each drive alone: PID on its position, a disturbance
            observer on its own motor model that estimates and cancels the load it sees;
            what a real drive can do) or ``computed_torque`` (through the twin's own
            model of the arm, for comparison).
        J_nom_kg_m2: The nominal shaft inertia each drive is tuned for, besides its rotor
            (SPEC: 1e-4 kg m^2 for q1..q3 and q7; ours 0.3e-4 for q4..q6) [kg m^2].
        observer_rad_s: Bandwidth of the disturbance observer [rad/s].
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
    controller: str = "pid_dob"
    J_nom_kg_m2: tuple[float, ...] = (1e-4, 1e-4, 1e-4, 0.3e-4, 0.3e-4, 0.3e-4, 1e-4)
    observer_rad_s: float = 300.0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise InputError(
                "controller", f"expected one of {', '.join(CONTROLLERS)}, got {self.controller!r}"
            )
        if len(self.J_nom_kg_m2) != 7 or any(not x >= 0 for x in self.J_nom_kg_m2):
            raise InputError("J_nom_kg_m2", f"expected 7 values >= 0, got {self.J_nom_kg_m2}")
        if not self.observer_rad_s > 0:
            raise InputError("observer_rad_s", f"expected > 0, got {self.observer_rad_s}")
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

    @property
    def nominal_inertia(self) -> tuple[float, ...]:
        """(J_E + J_nom) n^2 per drive: the inertia each drive's own loop assumes at its
        joint [kg m^2; kg for q7]."""
        return tuple(
            (je + jn) * n * n
            for je, jn, n in zip(self.J_E_kg_m2, self.J_nom_kg_m2, self.transmission, strict=True)
        )


@dataclass(frozen=True)
class MismatchDraw:
    """One draw of the twin's bodies against what its controllers are told.

    Attributes:
        link_mass: Factor on each link's mass, link1..link6.
        link_inertia: Factor on each link's inertias, link1..link6.
        payload_kg: The load at the tool (the controller is told the robot file's).
        friction: Factor on each joint's viscous and Coulomb friction, q1..q7.
        resistance: Factor on each motor's armature resistance, q1..q7.
    """

    link_mass: tuple[float, ...]
    link_inertia: tuple[float, ...]
    payload_kg: float
    friction: tuple[float, ...]
    resistance: tuple[float, ...]

    def as_dict(self) -> dict[str, object]:
        """For summary.json (rounded to what they mean)."""
        return {
            "link_mass": [round(x, 3) for x in self.link_mass],
            "link_inertia": [round(x, 3) for x in self.link_inertia],
            "payload_kg": round(self.payload_kg, 3),
            "friction": [round(x, 3) for x in self.friction],
            "resistance": [round(x, 3) for x in self.resistance],
        }


@dataclass(frozen=True)
class ModelMismatch:
    """``[twin.mismatch]``: how far the twin's bodies may differ from what the controllers
    are told, drawn once per run from ``seed``.

    Attributes:
        seed: The draw's seed.
        mass_frac, inertia_frac: Link masses and inertias within +- this fraction.
        friction_range: Friction factors between these (log-uniform).
        payload_max_kg: The payload at the tool between 0 and this [kg].
        resistance_frac: Motor resistances within +- this fraction.
    """

    seed: int = 1
    mass_frac: float = 0.2
    inertia_frac: float = 0.2
    friction_range: tuple[float, float] = (0.5, 2.0)
    payload_max_kg: float = 5.0
    resistance_frac: float = 0.1

    def __post_init__(self) -> None:
        for name in ("mass_frac", "inertia_frac", "resistance_frac"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise InputError(name, f"expected a fraction in [0, 1), got {getattr(self, name)}")
        lo, hi = self.friction_range
        if not 0.0 < lo <= hi:
            raise InputError("friction_range", f"expected 0 < low <= high, got {[lo, hi]}")
        if not self.payload_max_kg >= 0.0:
            raise InputError("payload_max_kg", f"expected >= 0, got {self.payload_max_kg}")

    def draw(self) -> MismatchDraw:
        import numpy as np

        rng = np.random.default_rng(self.seed)

        def around(frac: float, n: int) -> tuple[float, ...]:
            return tuple(float(x) for x in rng.uniform(1.0 - frac, 1.0 + frac, n))

        lo, hi = self.friction_range
        return MismatchDraw(
            link_mass=around(self.mass_frac, 6),
            link_inertia=around(self.inertia_frac, 6),
            payload_kg=float(rng.uniform(0.0, self.payload_max_kg)),
            friction=tuple(float(x) for x in np.exp(rng.uniform(np.log(lo), np.log(hi), 7))),
            resistance=around(self.resistance_frac, 7),
        )
