"""The program device (PD): streams the tool reference every control period.

It walks the path at constant tool speed and never looks past what has been appended.
When it catches up with the end of a path that is not finished, the tool holds its last
pose and the PD says so (``dry``); that is reported, not an error.
"""

from __future__ import annotations

from typing import NamedTuple

from control.errors import InputError
from control.path import PathSample, SplinePath

__all__ = ["PDOutput", "ProgramDevice"]


class PDOutput(NamedTuple):
    """One period's reference.

    Attributes:
        sample: r, a, b in the path's frame and the arc length reached [m].
        dry: True when the tool holds because the next segment has not arrived.
        done: True when the end of a finished path is reached.
    """

    sample: PathSample
    dry: bool
    done: bool


class ProgramDevice:
    """Streams a growing :class:`SplinePath` at constant speed.

    Args:
        path: The path; segments may be appended while the PD runs.
        speed_m_s: Tool speed along the path [m/s].
        dt_s: Control period [s].
        config: The configuration K the references are meant for (chosen by the caller
            at the first point, SPEC section 3).
    """

    def __init__(
        self, path: SplinePath, speed_m_s: float, dt_s: float, config: tuple[int, int, int]
    ) -> None:
        if not speed_m_s > 0 or not dt_s > 0:
            raise InputError("speed_m_s/dt_s", f"expected positive values, got {speed_m_s}, {dt_s}")
        self.path = path
        self.step_m = speed_m_s * dt_s
        self.config = config
        self.s_m = 0.0
        self._hint = 0
        self._started = False

    def step(self) -> PDOutput:
        """Advance one period (the first call gives the start point) and return the reference."""
        path = self.path
        if self._started:
            target = self.s_m + self.step_m
        else:
            target, self._started = 0.0, True
        end = path.length_m
        dry = done = False
        if target >= end:
            target = end
            if path.finished:
                done = True
            else:
                dry = self.s_m >= end
        self.s_m = target
        sample, self._hint = path.sample(target, self._hint)
        return PDOutput(sample, dry, done)
