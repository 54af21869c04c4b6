"""The project's one exception family.

Every error twincell raises on purpose derives from :class:`TwincellError`, carries the
data needed to act on it, and says in its message how to fix the cause.
"""

from __future__ import annotations


class TwincellError(Exception):
    """Root of every error raised by twincell."""


class InputError(TwincellError, ValueError):
    """A value handed to twincell has the wrong shape, type or content.

    Attributes:
        name: Name of the offending argument or field.
    """

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"{name}: {message}")
        self.name = name


class KinematicsError(TwincellError):
    """The inverse kinematics has no unique, finite answer for a pose."""


class UnreachableError(KinematicsError):
    """The wrist centre lies outside the arm's reach (|c3| > 1).

    Attributes:
        distance_m: Distance from the shoulder to the wrist centre [m].
        reach_min_m: Smallest reachable distance, |L2 - L3e| [m].
        reach_max_m: Largest reachable distance, L2 + L3e [m].
    """

    def __init__(self, distance_m: float, reach_min_m: float, reach_max_m: float) -> None:
        super().__init__(
            f"pose out of reach: the wrist centre is {distance_m:.6f} m from the shoulder, "
            f"the arm reaches {reach_min_m:.6f} m to {reach_max_m:.6f} m; move the target "
            "closer (or, with a redundant axis, move the base or the part)"
        )
        self.distance_m = distance_m
        self.reach_min_m = reach_min_m
        self.reach_max_m = reach_max_m


class ShoulderSingularityError(KinematicsError):
    """The wrist centre is on the z' axis of the base, so q1 is undefined.

    Attributes:
        radius_m: Horizontal distance of the wrist centre from the z' axis [m].
    """

    def __init__(self, radius_m: float) -> None:
        super().__init__(
            f"shoulder singularity: the wrist centre is {radius_m:.3e} m from the base's "
            "z' axis, q1 is undefined; pass q_prev to keep the previous q1"
        )
        self.radius_m = radius_m


class WristSingularityError(KinematicsError):
    """q5 = 0: the axes of joints 4 and 6 coincide, so q4 is undefined.

    Attributes:
        s5: The sine of q5 that was found.
    """

    def __init__(self, s5: float) -> None:
        super().__init__(
            f"wrist singularity: sin(q5) = {s5:.3e}, q4 is undefined; pass q_prev to "
            "keep the previous q4"
        )
        self.s5 = s5
