"""Joint limits of the seven coordinates q1..q6 [rad] and q7 [m]."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from control.errors import InputError

__all__ = ["JointLimits"]


@dataclass(frozen=True)
class JointLimits:
    """Lower and upper limits of q1..q7.

    Args:
        lower: q1..q6 [rad] and q7 [m], seven values.
        upper: Likewise, each above its lower limit.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    center: tuple[float, ...] = field(init=False, repr=False)
    half_range: tuple[float, ...] = field(init=False, repr=False)
    inv_half_range: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lower = tuple(float(v) for v in self.lower)
        upper = tuple(float(v) for v in self.upper)
        if len(lower) != 7 or len(upper) != 7:
            raise InputError(
                "limits", f"expected 7 lower and 7 upper limits, got {len(lower)} and {len(upper)}"
            )
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=True), start=1):
            if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
                raise InputError(
                    f"limits of q{i}", f"expected finite lower < upper, got [{lo}, {hi}]"
                )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(
            self, "center", tuple(0.5 * (lo + hi) for lo, hi in zip(lower, upper, strict=True))
        )
        object.__setattr__(
            self, "half_range", tuple(0.5 * (hi - lo) for lo, hi in zip(lower, upper, strict=True))
        )
        object.__setattr__(self, "inv_half_range", tuple(1.0 / h for h in self.half_range))

    @classmethod
    def symmetric(cls, q_max_rad: float, q7_min_m: float, q7_max_m: float) -> JointLimits:
        """Limits +-q_max_rad on q1..q6 (the paper's simulation: pi) and [q7_min, q7_max]."""
        return cls((-q_max_rad,) * 6 + (q7_min_m,), (q_max_rad,) * 6 + (q7_max_m,))

    def violations(self, q: Sequence[float], q7: float, tol: float = 1e-9) -> list[int]:
        """Joint numbers (1..7) outside their limits by more than ``tol``."""
        values = list(q) + [q7]
        return [
            i + 1
            for i, v in enumerate(values)
            if v < self.lower[i] - tol or v > self.upper[i] + tol
        ]

    def contains_batch(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Shape (N,): True where every q1..q6 of the rows of ``q`` (N, 6) is inside."""
        lo = np.asarray(self.lower[:6]) - tol
        hi = np.asarray(self.upper[:6]) + tol
        return np.all((q >= lo) & (q <= hi), axis=1)
