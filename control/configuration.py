"""Automatic choice of the initial configuration K (SPEC section 3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from control.errors import KinematicsError
from control.ik_batch import ik_batch
from control.indicators import indicators_batch
from control.kinematics import CONFIGURATIONS, ArmGeometry
from control.limits import JointLimits

__all__ = ["ConfigChoice", "NoConfigurationError", "choose_config"]


class NoConfigurationError(KinematicsError):
    """No configuration reaches the start of the path inside every joint limit.

    Attributes:
        reasons: For each configuration K, why it was rejected.
    """

    def __init__(self, reasons: dict[tuple[int, int, int], str]) -> None:
        lines = "; ".join(f"K={k}: {why}" for k, why in reasons.items())
        super().__init__(
            "no configuration reaches the path's first points inside the joint limits "
            f"({lines}); move the path or the part nearer the arm"
        )
        self.reasons = reasons


@dataclass(frozen=True)
class ConfigChoice:
    """The chosen K and what every candidate scored.

    Attributes:
        config: K = (k1, k2, k3), k1 the actual sign of the shoulder turn at the first point.
        worst: The chosen K's worst indicator, max over J1..J4 and the points.
        scores: For every admissible K, its worst indicator.
        spread: For every admissible K, the tie-breaker: the largest over the points of
            the sum of every joint's normalised distance from its range centre and J2..J4.
    """

    config: tuple[int, int, int]
    worst: float
    scores: dict[tuple[int, int, int], float]
    spread: dict[tuple[int, int, int], float]


def choose_config(
    geom: ArmGeometry,
    limits: JointLimits,
    r: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    q7: float = 0.0,
) -> ConfigChoice:
    """Pick the configuration farthest from limits and singularities over a stretch.

    Args:
        geom: Link lengths.
        limits: Joint limits; a configuration must keep q1..q6 inside them everywhere.
        r, a, b: The first point(s) of the path in the base frame, shape (N, 3) or (3,).
        q7: The redundant coordinate at those points [m] (enters J1).

    Returns:
        The configuration with the lowest worst indicator. Where several share it (J1 is
        a max over joints, so configurations that differ only in joints below the worst
        one tie), the one whose joints are, summed, farthest from their limits and from
        the singularities wins; then the first in CONFIGURATIONS order.

    Raises:
        NoConfigurationError: no configuration is valid at every point.
    """
    r, a, b = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (r, a, b))
    scores: dict[tuple[int, int, int], float] = {}
    spread: dict[tuple[int, int, int], float] = {}
    reasons: dict[tuple[int, int, int], str] = {}
    center = np.asarray(limits.center[:6])
    half = np.asarray(limits.half_range[:6])
    for k in CONFIGURATIONS:
        sol = ik_batch(geom, r, a, b, k)
        if not np.all(sol.reachable):
            reasons[k] = f"out of reach at point {int(np.argmin(sol.reachable))}"
            continue
        if not np.all(sol.valid):
            reasons[k] = f"singular at point {int(np.argmin(sol.valid))}"
            continue
        inside = limits.contains_batch(sol.q)
        if not np.all(inside):
            reasons[k] = f"outside the joint limits at point {int(np.argmin(inside))}"
            continue
        J = indicators_batch(geom, limits, sol.q, np.full(len(r), q7))
        k1 = 0
        if k[0]:  # the actual sign of the turn at the first point, as in (2)
            Rx, Ry = r[0, :2] - geom.L4 * a[0, :2]
            k1 = 1 if -np.arctan2(Rx, Ry) <= 0.0 else -1
        key = (k1, k[1], k[2])
        scores[key] = round(float(J.max()), 12)
        joint_sum = np.sum(np.abs(sol.q - center) / half, axis=1)
        spread[key] = float(np.max(joint_sum + J[:, 1:].sum(axis=1)))
    if not scores:
        raise NoConfigurationError(reasons)
    best = min(scores, key=lambda key: (scores[key], spread[key]))
    return ConfigChoice(config=best, worst=scores[best], scores=scores, spread=spread)
