"""Mapping between the model's joints q and a controller's joints J (SPEC section 8).

q_i = sign_i J_i + offset_i for i = 1..6, and base-frame vectors p' = Rz(base_rz) p_ctrl.
The numbers are data in the robot description, not code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from control.errors import InputError

__all__ = ["JointMap"]


@dataclass(frozen=True)
class JointMap:
    """q = sign * J + offset, per joint; vectors p' = Rz(base_rz_rad) p_ctrl.

    Args:
        sign: +1 or -1 for each of the six joints.
        offset_rad: Offsets [rad], six values.
        base_rz_rad: Rotation about z from the controller's base frame to ours [rad].
    """

    sign: tuple[int, ...]
    offset_rad: tuple[float, ...]
    base_rz_rad: float = 0.0

    def __post_init__(self) -> None:
        if len(self.sign) != 6 or any(s not in (-1, 1) for s in self.sign):
            raise InputError("joint_map.sign", f"expected six values of +1 or -1, got {self.sign}")
        if len(self.offset_rad) != 6 or not all(math.isfinite(v) for v in self.offset_rad):
            raise InputError(
                "joint_map.offset", f"expected six finite offsets, got {self.offset_rad}"
            )

    def to_model(self, J: Sequence[float]) -> np.ndarray:
        """Controller joints J1..J6 [rad] to the model's q1..q6 [rad]."""
        return np.asarray(self.sign, dtype=float) * np.asarray(J, dtype=float)[:6] + np.asarray(
            self.offset_rad
        )

    def to_controller(self, q: Sequence[float]) -> np.ndarray:
        """The model's q1..q6 [rad] to controller joints J1..J6 [rad]."""
        return (np.asarray(q, dtype=float)[:6] - np.asarray(self.offset_rad)) * np.asarray(
            self.sign, dtype=float
        )

    def vector_to_model(self, p_ctrl: Sequence[float]) -> np.ndarray:
        """A vector in the controller's base frame to ours: Rz(base_rz) p."""
        c, s = math.cos(self.base_rz_rad), math.sin(self.base_rz_rad)
        x, y, z = np.asarray(p_ctrl, dtype=float)
        return np.array([c * x - s * y, s * x + c * y, z])
