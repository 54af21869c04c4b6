"""The conveyor's drive as data (``scenes/drives/*.toml``): motor, gearbox, drum,
friction, encoder and the paper's PI, in one file that the twin's scenes, the emulated
board and the firmware's build all read, so their numbers cannot drift apart."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from control.errors import TwincellError

__all__ = ["DEFAULT_DRIVE_FILE", "ConveyorDrive", "firmware_header", "load_conveyor_drive"]

DEFAULT_DRIVE_FILE = (
    Path(__file__).resolve().parent.parent / "scenes" / "drives" / "conveyor_belt.toml"
)
"""The rv2fb cells' conveyor drive."""

STANDARD_GRAVITY_M_S2 = 9.80665

REFERENCE_ACCEL_SHARE = 0.7
"""The share of ``accel_max_m_s2`` the firmware's reference keeps to: the belt's position
loop lags its reference and then catches up, which adds to the reference's acceleration
(by 30 % seen on the emulated board, tests/test_conveyor_motor_rule.py)."""


@dataclass(frozen=True)
class ConveyorDrive:
    """The conveyor's drive.

    Attributes:
        name: What it is.
        R_ohm, L_H: Armature resistance [Ohm] and inductance [H].
        K_M_Nm_A, K_w_Vs_rad: Torque and back-EMF constants.
        J_E_kg_m2: Rotor inertia [kg m^2].
        gear_ratio: Gearbox ratio.
        drum_radius_m: The belt drum's radius [m].
        viscous_N_s_m, coulomb_N: Friction at the belt [N s/m], [N].
        supply_V: The driver's supply [V].
        counts_per_rev: Encoder counts per drum turn (quadrature).
        kp_V_m, ki_V_m_s: The PI on the belt's position error [V/m], [V/(m s)].
        speed_max_m_s: The firmware's reference goes at most this fast [m/s].
        reversal_min_s: The motor's least time between two reversals of the belt [s]
            (a reversal: moving at least ``reversal_speed_m_s`` one way after moving so
            the other); the firmware holds the belt at rest until it has passed.
        reversal_speed_m_s: The belt's speed that counts as a direction [m/s].
        accel_max_m_s2: The belt's largest acceleration [m/s^2]: the firmware's
            reference never changes speed faster.
        part_friction: The static friction coefficient of a part on the belt: the belt
            slides it at accelerations above ``part_friction * g``.
        path: The file it was read from.
    """

    name: str
    R_ohm: float
    L_H: float
    K_M_Nm_A: float
    K_w_Vs_rad: float
    J_E_kg_m2: float
    gear_ratio: float
    drum_radius_m: float
    viscous_N_s_m: float
    coulomb_N: float
    supply_V: float
    counts_per_rev: int
    kp_V_m: float
    ki_V_m_s: float
    speed_max_m_s: float
    reversal_min_s: float
    reversal_speed_m_s: float
    accel_max_m_s2: float
    part_friction: float
    path: Path

    @property
    def reference_accel_m_s2(self) -> float:
        """The acceleration the firmware's reference keeps to [m/s^2], so that the belt's
        own stays within ``accel_max_m_s2``."""
        return REFERENCE_ACCEL_SHARE * self.accel_max_m_s2

    @property
    def slide_accel_m_s2(self) -> float:
        """The belt's acceleration above which a part on it slides [m/s^2]."""
        return self.part_friction * STANDARD_GRAVITY_M_S2

    @property
    def m_per_count(self) -> float:
        """Belt travel per encoder count [m]."""
        return 2.0 * math.pi * self.drum_radius_m / self.counts_per_rev


def load_conveyor_drive(path: Path = DEFAULT_DRIVE_FILE) -> ConveyorDrive:
    """Read a drive file: every key required, none unknown, numbers positive (friction
    and kI may be 0)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise TwincellError(f"{path}: cannot read the conveyor drive: {e}") from e
    names = [f.name for f in fields(ConveyorDrive) if f.name != "path"]
    unknown = sorted(set(data) - set(names))
    missing = [n for n in names if n not in data]
    if unknown or missing:
        raise TwincellError(f"{path}: unknown keys {unknown}, missing keys {missing}")
    values: dict[str, object] = {"name": str(data["name"])}
    for n in names[1:]:
        v = data[n]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise TwincellError(f"{path}: {n}: expected a number, got {v!r}")
        may_be_zero = n in ("viscous_N_s_m", "coulomb_N", "ki_V_m_s", "reversal_min_s")
        if v < 0 or (v == 0 and not may_be_zero):
            raise TwincellError(f"{path}: {n}: expected a positive number, got {v}")
        if n == "counts_per_rev" and v != int(v):
            raise TwincellError(f"{path}: {n}: expected a whole number, got {v}")
        values[n] = int(v) if n == "counts_per_rev" else float(v)
    return ConveyorDrive(**values, path=path)


def _c_float(x: float) -> str:
    """A C float literal (``20000.0f``)."""
    return f"{float(x)!r}f"


def firmware_header(drive: ConveyorDrive) -> str:
    """The firmware's ``drive.h``: the drive's numbers at the firmware's edge units
    (micrometres, volts)."""
    return (
        f"// Made from {drive.path.name} by hardware/conveyor_drive.py: do not edit.\n"
        f"// {drive.name}\n"
        "#pragma once\n"
        f"#define COUNTS_PER_REV {drive.counts_per_rev}L\n"
        f"#define DRUM_RADIUS_UM {_c_float(drive.drum_radius_m * 1e6)}\n"
        f"#define SUPPLY_V {_c_float(drive.supply_V)}\n"
        f"#define KP_V_PER_M {_c_float(drive.kp_V_m)}\n"
        f"#define KI_V_PER_M_S {_c_float(drive.ki_V_m_s)}\n"
        f"#define REF_SPEED_UM_S {_c_float(drive.speed_max_m_s * 1e6)}\n"
        f"#define REVERSAL_MIN_MS {round(drive.reversal_min_s * 1000)}UL\n"
        f"#define REVERSAL_SPEED_UM_S {_c_float(drive.reversal_speed_m_s * 1e6)}\n"
        f"#define ACCEL_MAX_UM_S2 {_c_float(drive.reference_accel_m_s2 * 1e6)}\n"
    )
