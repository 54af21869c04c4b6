"""The move to the path's start: the robot starts wherever it stands; a stance outside
the joint limits is refused, otherwise the arm is brought to the start in joint space at
a fraction of the joints' speeds (a smoothstep, at rest at both ends), then settles."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

from control.errors import TwincellError

__all__ = ["SETTLE_S", "StartError", "check_stance", "joint_move"]

SETTLE_S = 0.5
"""Held at the path's start before the path begins [s]."""


class StartError(TwincellError):
    """The robot cannot be brought to the path's start safely."""


def check_stance(q: Sequence[float], lo: Sequence[float], hi: Sequence[float]) -> None:
    """Raise :class:`StartError` naming the first joint of q1..q6 [rad] outside its
    limits."""
    for j in range(6):
        if not lo[j] - 1e-6 <= q[j] <= hi[j] + 1e-6:
            raise StartError(
                f"the robot stands with q{j + 1} = {math.degrees(q[j]):.1f} deg, outside "
                f"[{math.degrees(lo[j]):.0f}, {math.degrees(hi[j]):.0f}]; move it by hand"
            )


def joint_move(
    q_from: Sequence[float],
    q_to: Sequence[float],
    step_max: Sequence[float],
    speed_frac: float,
    settle_periods: int,
) -> Iterator[tuple[float, ...]]:
    """The joint references of each period from ``q_from`` to ``q_to``, no joint faster
    than ``speed_frac`` of its one-period travel ``step_max`` [rad], then
    ``settle_periods`` at ``q_to``."""
    periods = math.ceil(
        max(abs(q_to[j] - q_from[j]) / (speed_frac * step_max[j]) for j in range(6))
    )
    n = max(1, math.ceil(1.5 * periods))  # the smoothstep's top speed is 1.5 times its mean
    for k in range(1, n + settle_periods + 1):
        u = min(k / n, 1.0)
        s = u * u * (3.0 - 2.0 * u)
        yield tuple(q_from[j] + s * (q_to[j] - q_from[j]) for j in range(6))
