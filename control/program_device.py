"""The program device (PD): streams the tool reference every control period.

It walks the path at constant tool speed and never looks past what has been appended.
When it catches up with the end of a path that is not finished, the tool holds its last
pose and the PD says so (``dry``); that is reported, not an error.

With an acceleration limit it slows where the path bends more tightly than the tool's
speed allows (a corner a tenth of a millimetre round, which a path within a tolerance
of a sharp-cornered part has): the speed at most sqrt(a / kappa) there, reached by
braking at most ``a`` before it and regained at most ``a`` after, over what is appended
(at the end of a path still growing, as if it went on straight; at the end of a finished
one, braking to a stop).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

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
        accel_m_s2: The tool's acceleration limit along and across the path [m/s^2]:
            slower where the path bends (see the module); None: the constant speed
            everywhere (the paper's).
    """

    def __init__(
        self,
        path: SplinePath,
        speed_m_s: float,
        dt_s: float,
        config: tuple[int, int, int],
        ramp_s: float = 0.0,
        accel_m_s2: float | None = None,
    ) -> None:
        if not speed_m_s > 0 or not dt_s > 0:
            raise InputError("speed_m_s/dt_s", f"expected positive values, got {speed_m_s}, {dt_s}")
        if not ramp_s >= 0:
            raise InputError("ramp_s", f"expected a non-negative time, got {ramp_s}")
        if accel_m_s2 is not None and not (accel_m_s2 > 0 and math.isfinite(accel_m_s2)):
            raise InputError("accel_m_s2", f"expected a positive acceleration, got {accel_m_s2}")
        self.path = path
        self.step_m = speed_m_s * dt_s
        self.config = config
        self.ramp_periods = ramp_s / dt_s
        self.accel_m_s2 = accel_m_s2
        self.dt_s = dt_s
        self.s_m = 0.0
        self.slowest_m_s = speed_m_s
        """The lowest speed the acceleration limit asked for so far, the stop at the end
        of the path aside [m/s]."""
        self._stop_m = 0.0 if accel_m_s2 is None else speed_m_s**2 / (2.0 * accel_m_s2)
        self._hint = 0
        self._started = False
        self._k = 0
        self._last_step = 0.0
        self._env = np.zeros(0)  # the highest speed at each sample [m/s]
        self._vlim2 = np.zeros(0)  # the bend's own limit there, squared
        self._s = np.zeros(0)  # the samples' arc lengths [m]
        self._env_finished = False  # whether the envelope brakes to the path's end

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
            if self.accel_m_s2 is not None:
                step = self._limited(step)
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
        self._last_step = target - self.s_m
        self.s_m = target
        sample, self._hint = path.sample(target, self._hint)
        return PDOutput(sample, dry, done)

    def _limited(self, step: float) -> float:
        """This period's step under the acceleration limit: no faster than the envelope
        where the tool is, and no more than ``a dt`` faster than the last period."""
        if len(self._env) != len(self.path.s_list) or self._env_finished != self.path.finished:
            self._envelope()
        dt = self.dt_s
        env, i = self._env, self._hint
        s_list = self.path.s_list
        v_env = float(env[i])
        if i + 1 < len(env):  # v^2 between the samples about the tool (braking: exact)
            t = (self.s_m - s_list[i]) / (s_list[i + 1] - s_list[i])
            t = min(max(t, 0.0), 1.0)
            v_env = math.sqrt((1.0 - t) * v_env**2 + t * float(env[i + 1]) ** 2)
        # no faster than lets the period's end be within the envelope, which falls (v^2)
        # by 2 a per metre when braking: v^2 = E - 2 a v dt
        adt = self.accel_m_s2 * dt
        v_env = math.sqrt(adt * adt + v_env * v_env) - adt
        v = max(min(step / dt, v_env, self._last_step / dt + adt), adt)  # adt: the stop
        stopping = self.path.finished and self.path.length_m - self.s_m < self._stop_m
        if v_env < self.slowest_m_s and not stopping:  # a bend asks for it
            self.slowest_m_s = v_env
        return v * dt

    def _envelope(self) -> None:
        """The speed envelope over the samples from the tool's on (segments appended):
        each bend's sqrt(a / kappa) (the path's curvature at its samples, worked out when
        each segment was prepared), and braking at ``a`` before it."""
        path, a = self.path, self.accel_m_s2
        n_old, n = len(self._vlim2), len(path.s_list)
        if n > n_old:
            kappa = np.asarray(path.k_list[n_old:], dtype=float)
            self._vlim2 = np.concatenate([self._vlim2, a / np.maximum(kappa, 1e-12)])
            self._s = np.concatenate([self._s, path.s_list[n_old:]])
            self._env = np.concatenate([self._env, np.zeros(n - n_old)])
            if n_old:  # the old end's own limit back (it stood for the end)
                self._vlim2[n_old - 1] = a / max(path.k_list[n_old - 1], 1e-12)
        # the end of a finished path is a stop; else as if straight (a segment continues it)
        self._env_finished = path.finished
        self._vlim2[-1] = 0.0 if self._env_finished else np.inf
        # v(s)^2 = min over s' >= s of vlim(s')^2 + 2 a (s' - s), from the tool on
        i0 = min(self._hint, n - 1)
        s_all = self._s[i0:]
        key = self._vlim2[i0:] + 2.0 * a * s_all
        reach = np.minimum.accumulate(key[::-1])[::-1] - 2.0 * a * s_all
        self._env[i0:] = np.sqrt(np.maximum(reach, 0.0))
