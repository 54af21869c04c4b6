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

from control import stream_core as sc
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
        # the compiled core's state and constants (control.stream_core.pd_step)
        self._st = np.zeros(sc.N_PD)
        self._st[sc.PD_SLOWEST] = speed_m_s
        stop_m = 0.0 if accel_m_s2 is None else speed_m_s**2 / (2.0 * accel_m_s2)
        self._c = np.array(
            [
                self.step_m,
                self.ramp_periods,
                math.nan if accel_m_s2 is None else accel_m_s2,
                dt_s,
                stop_m,
            ]
        )
        self._out = np.empty(sc.N_SAMPLE)
        self._env = np.zeros(0)  # the highest speed at each sample [m/s]
        self._vlim2 = np.zeros(0)  # the bend's own limit there, squared
        self._s = np.zeros(0)  # the samples' arc lengths [m]
        self._env_finished = False  # whether the envelope brakes to the path's end

    @property
    def s_m(self) -> float:
        """The arc length reached [m]."""
        return float(self._st[sc.PD_S])

    @property
    def slowest_m_s(self) -> float:
        """The lowest speed the acceleration limit asked for so far, the stop at the end
        of the path aside [m/s]."""
        return float(self._st[sc.PD_SLOWEST])

    def step(self) -> PDOutput:
        """Advance one period (the first call gives the start point) and return the
        reference (:func:`control.stream_core.pd_step`)."""
        samples, end_m, finished, env = self.prepare()
        flags = sc.pd_step(
            self._st, self._c, samples, len(samples), end_m, finished, env, self._out
        )
        s, x, y, z, ax, ay, az, bx, by, bz = self._out.tolist()
        sample = PathSample((x, y, z), (ax, ay, az), (bx, by, bz), s)
        return PDOutput(sample, bool(flags & sc.DRY), bool(flags & sc.DONE))

    def kernel_data(self) -> tuple[np.ndarray, np.ndarray]:
        """The state and constants :func:`control.stream_core.pd_step` takes (the same
        arrays for the PD's life: a caller may keep them)."""
        return self._st, self._c

    def prepare(self) -> tuple[np.ndarray, float, bool, np.ndarray]:
        """The rest of a period's data for ``pd_step``, as the path is now: its samples,
        length and whether it is finished, and the speed envelope (worked out anew when
        the path grew or was finished)."""
        path = self.path
        if not len(path.s_list):
            raise InputError("path", "the path is empty; append a segment first")
        if self.accel_m_s2 is not None and (
            len(self._env) != len(path.s_list) or self._env_finished != path.finished
        ):
            self._envelope()
        return path.samples, path.length_m, path.finished, self._env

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
        i0 = min(int(self._st[sc.PD_HINT]), n - 1)
        s_all = self._s[i0:]
        key = self._vlim2[i0:] + 2.0 * a * s_all
        reach = np.minimum.accumulate(key[::-1])[::-1] - 2.0 * a * s_all
        self._env[i0:] = np.sqrt(np.maximum(reach, 0.0))
