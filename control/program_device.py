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
        ramp_s: Time to reach ``speed_m_s`` from rest at the start, along a smoothstep
            (3 x^2 - 2 x^3) of the speed; 0 starts at full speed. A ramp delays every
            later point by ``ramp_s / 2``.
    """

    def __init__(
        self,
        path: SplinePath,
        speed_m_s: float,
        dt_s: float,
        config: tuple[int, int, int],
        ramp_s: float = 0.0,
    ) -> None:
        if not speed_m_s > 0 or not dt_s > 0:
            raise InputError("speed_m_s/dt_s", f"expected positive values, got {speed_m_s}, {dt_s}")
        if not ramp_s >= 0:
            raise InputError("ramp_s", f"expected a non-negative time, got {ramp_s}")
        self.path = path
        self.step_m = speed_m_s * dt_s
        self.config = config
        self.ramp_periods = ramp_s / dt_s
        self.s_m = 0.0
        self._hint = 0
        self._started = False
        self._k = 0

    def step(self) -> PDOutput:
        """Advance one period (the first call gives the start point) and return the reference."""
        path = self.path
        if self._started:
            self._k += 1
            step = self.step_m
            if self._k < self.ramp_periods:
                # Mean of the smoothstep over the period, so the ramp's delay is exact.
                x0, x1 = (self._k - 1) / self.ramp_periods, self._k / self.ramp_periods
                step *= (x1**3 - x1**4 / 2 - x0**3 + x0**4 / 2) * self.ramp_periods
            target = self.s_m + step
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
