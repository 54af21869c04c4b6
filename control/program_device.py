"""The program device (PD): streams the tool reference every control period.

It walks the path at constant tool speed and never looks past what has been appended.
When it catches up with the end of a path that is not finished, the tool holds its last
pose and the PD says so (``dry``); that is reported, not an error.

With an acceleration limit it slows where the path bends more tightly than the tool's
speed allows (a corner a tenth of a millimetre round, which a path within a tolerance
of a sharp-cornered part has): the speed at most sqrt(a / kappa) there, reached by
braking at most ``a`` before it and regained at most ``a`` after, over what is appended
(braking to a stop at its end, finished or still growing: the tool that catches up with
a path still growing stops there within ``a``, not in one period). Given the arm's own
limit too (:mod:`control.joint_envelope`: where the joints would need more than a share
of their speed or acceleration, near the wrist's singular pose, round a bend), it slows
before that stretch the same way.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.ndimage import maximum_filter1d

from control import stream_core as sc
from control.errors import InputError
from control.path import PathSample, SplinePath

__all__ = ["ARM_Q7_M", "PDOutput", "ProgramDevice"]

# The arm's cap is taken over a window of samples ahead of the tool (20 mm at the paths'
# 0.2 mm), again when the tool has gone a quarter of it on or q7 has moved 1 mm: far
# more than the stopping distance (0.6 mm from 25 mm/s at 0.5 m/s^2)
_ARM_WINDOW = 100
BEND_WINDOW = 5
"""A sample's bend is the tightest within this many samples either way (1 mm at the
paths' 0.2 mm): the curvature of a spline through a camera's contour wavers from sample
to sample, and a speed that followed it would waver too (the arm's elbow drive chased it,
a 0.27 mm spike of the tool's error in lockstep)."""
_ARM_STRIDE = 25
ARM_Q7_M = 1e-3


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
        joints: The arm's speed cap along the path
            (:class:`control.joint_envelope.JointEnvelope`), with ``accel_m_s2`` only;
            None: the path's bends alone.
    """

    def __init__(
        self,
        path: SplinePath,
        speed_m_s: float,
        dt_s: float,
        config: tuple[int, int, int],
        ramp_s: float = 0.0,
        accel_m_s2: float | None = None,
        joints=None,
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
        if joints is not None and accel_m_s2 is None:
            raise InputError("joints", "the arm's speed cap needs an acceleration limit")
        self.joints = joints
        self.q7_m = 0.0  # where the arm's cap is taken, the axis's q7 [m] (prepare's)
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
        self._bend2 = np.zeros(0)  # the bend's limit alone, squared (the arm's aside)
        self._kappa = np.zeros(0)  # the path's curvature at its samples [1/m]
        self._s = np.zeros(0)  # the samples' arc lengths [m]
        self._acc = np.zeros(0)  # the acceleration along the path allowed at each [m/s^2]
        self._arm_q7, self._arm_from = math.inf, 0  # where and from which sample it was

    def ramp_speed(self, s_m: np.ndarray) -> np.ndarray:
        """The tool's speed over the start's ramp at arc lengths ``s_m`` [m/s] (its full
        speed beyond): for a planner that times the path, as :meth:`prepare`'s envelope
        does for the bends."""
        s_m = np.asarray(s_m, dtype=float)
        v = self.step_m / self.dt_s
        T = self.ramp_periods * self.dt_s
        if T <= 0.0:
            return np.full(s_m.shape, v)
        # the smoothstep in time, x = t / T: v(x) = V (3 x^2 - 2 x^3), s(x) = V T (x^3 - x^4 / 2)
        x = np.linspace(0.0, 1.0, 257)
        s_x = v * T * (x**3 - 0.5 * x**4)
        on = np.interp(np.clip(s_m, 0.0, s_x[-1]), s_x, x)
        return np.where(s_m < s_x[-1], v * (3.0 * on**2 - 2.0 * on**3), v)

    @property
    def s_m(self) -> float:
        """The arc length reached [m]."""
        return float(self._st[sc.PD_S])

    @property
    def slowest_m_s(self) -> float:
        """The lowest speed the envelope (the bends', the arm's) held the tool to so far,
        the ramp at the start and the stop at the end of the path aside [m/s]."""
        return float(self._st[sc.PD_SLOWEST])

    @property
    def slowest_at_m(self) -> float | None:
        """The arc length where the tool was slowest [m] (None: never held below its
        speed, or no acceleration limit)."""
        if self.accel_m_s2 is None or self.slowest_m_s >= self.step_m / self.dt_s:
            return None
        return float(self._st[sc.PD_SLOWEST_S])

    def slowest_cause(self) -> str | None:
        """What held the tool to its slowest: ``bend`` (the path's curvature) or
        ``joints`` (the arm's speed or acceleration, :mod:`control.joint_envelope`); None
        where it was never held below its speed."""
        at = self.slowest_at_m
        if at is None:
            return None
        i = min(int(np.searchsorted(self._s, at)), len(self._s) - 1)
        lo, hi = max(i - 5, 0), min(i + 6, len(self._s))  # (about the tool there)
        return "bend" if self._bend2[lo:hi].min() <= self._vlim2[lo:hi].min() else "joints"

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

    def prepare(self, q7_m: float | None = None) -> tuple[np.ndarray, float, bool, np.ndarray]:
        """The rest of a period's data for ``pd_step``, as the path is now: its samples,
        length and whether it is finished, and the speed envelope (worked out anew when
        the path grew; the arm's cap on new samples at ``q7_m``, the
        axis's measured q7 [m], when given)."""
        if q7_m is not None:
            self.q7_m = q7_m
        path = self.path
        if not len(path.s_list):
            raise InputError("path", "the path is empty; append a segment first")
        if self.accel_m_s2 is not None and len(self._env) != len(path.s_list):
            self._envelope()
        return path.samples, path.length_m, path.finished, self._env

    def follow(self, q7_m: float) -> None:
        """The arm's cap over the stretch ahead taken anew at ``q7_m``, the axis's measured
        q7 [m], once q7 has moved or the tool has gone on since it was last taken (the
        joints' needs depend on where the axis has put the path); a period's call costs
        nothing otherwise."""
        if not self.follow_due(q7_m):
            return
        hint = min(int(self._st[sc.PD_HINT]), len(self._env) - 1)
        i1 = self._arm_window(q7_m, hint)
        self._reach(hint, i1)

    def follow_due(self, q7_m: float) -> bool:
        """Whether :meth:`follow` at ``q7_m`` would take the arm's cap anew (q7 has moved
        ``ARM_Q7_M`` or the tool a quarter of the window on since it was last taken); a
        call that may wait can be put off a few periods: the window reaches far past the
        stopping distance."""
        if self.joints is None or not len(self._env):
            return False
        hint = min(int(self._st[sc.PD_HINT]), len(self._env) - 1)
        return abs(q7_m - self._arm_q7) >= ARM_Q7_M or hint >= self._arm_from + _ARM_STRIDE

    def _arm_window(self, q7_m: float, i0: int) -> int:
        """The arm's cap and acceleration at samples [i0, i1) (the window ahead of the
        tool) at ``q7_m``, into the limits; returns i1."""
        n = len(self._vlim2)
        i1 = min(n, i0 + _ARM_WINDOW)
        lo = max(i0 - 2, 0)  # two samples back: the first one's q''
        cap2, acc = self.joints.limits(self.path.samples[lo:i1], q7_m)
        self._vlim2[i0:i1] = np.minimum(self._bend2[i0:i1], cap2[i0 - lo :])
        self._acc[i0:i1] = acc[i0 - lo :]
        self._vlim2[i1:] = self._bend2[i1:]  # (taken again when the window gets there)
        self._acc[i1:] = self.accel_m_s2
        self._end_limit()
        self._arm_q7, self._arm_from = q7_m, i0
        return i1

    def _end_limit(self) -> None:
        """The path's last sample: a stop, finished or not (what comes after is not known:
        a segment appended before the tool gets there lifts it, and the brake is short,
        v^2 / 2a: 0.6 mm at 25 mm/s and 0.5 m/s^2; running into the end at speed would
        stop the tool in one period)."""
        self._vlim2[-1] = 0.0

    def _reach(self, i0: int, i1: int) -> None:
        """The envelope at samples [i0, i1) from the limits there and the envelope at i1
        (unchanged), in the two passes of a time-optimal parametrisation: braking in time
        for every limit ahead, v(s)^2 = min over s' >= s of vlim(s')^2 + 2 A(s, s'), and
        speeding up no faster than allowed from the tool's speed now, v(s)^2 <= min over
        s' <= s of vlim(s')^2 + 2 A(s', s) (A: the acceleration's integral between)."""
        s_w = self._s[i0 : i1 + 1]
        acc = self._acc[i0 : i1 + 1]
        # the acceleration over each sample's step: the lower of its two ends'
        steps = np.minimum(acc[:-1], acc[1:]) * np.diff(s_w)
        A = np.concatenate([[0.0], np.cumsum(steps)])  # to each sample from i0
        m = i1 - i0
        key = self._vlim2[i0:i1] + 2.0 * A[:m]
        if i1 < len(self._s):  # the envelope beyond, as it is
            key = np.minimum(key, self._env[i1] ** 2 + 2.0 * A[m])
        back = np.minimum.accumulate(key[::-1])[::-1] - 2.0 * A[:m]
        # from the tool's speed now, and the period's step of the kernel's own (which
        # keeps a dt below a falling envelope: the forward pass's start is where the
        # envelope was for it)
        adt = self.accel_m_s2 * self.dt_s
        v0 = self._st[sc.PD_LAST] / self.dt_s + adt
        start = self._vlim2[i0:i1].copy()
        start[0] = min(start[0], v0 * v0)
        fwd = np.minimum.accumulate(start - 2.0 * A[:m]) + 2.0 * A[:m]
        if self.joints is None:
            fwd = back  # (the bends alone: the constant a, which the kernel keeps to)
        self._env[i0:i1] = np.sqrt(np.maximum(np.minimum(back, fwd), 0.0))

    def _envelope(self) -> None:
        """The speed envelope over the samples from the tool's on (segments appended):
        each bend's sqrt(a / kappa) (the path's curvature at its samples, worked out when
        each segment was prepared), the arm's cap over the window ahead, and braking at
        ``a`` before them."""
        path, a = self.path, self.accel_m_s2
        n_old, n = len(self._vlim2), len(path.s_list)
        if n > n_old:
            self._kappa = np.concatenate([self._kappa, path.k_list[n_old:]])
            # each sample's bend: the tightest within BEND_WINDOW samples either way (a
            # contour's curvature wavers from sample to sample; the speed would too)
            w = BEND_WINDOW
            lo = max(0, n_old - w)
            k = self._kappa[max(0, lo - w) :]
            tight = maximum_filter1d(k, 2 * w + 1, mode="nearest")[lo - max(0, lo - w) :]
            bend2 = a / np.maximum(tight, 1e-12)
            self._bend2 = np.concatenate([self._bend2[:lo], bend2])
            self._acc = np.concatenate([self._acc, np.full(n - n_old, a)])
            self._vlim2 = np.concatenate([self._vlim2, bend2[n_old - lo :]])
            # (the samples before the old end: their bends may be tighter now)
            self._vlim2[lo:n_old] = np.minimum(self._vlim2[lo:n_old], bend2[: n_old - lo])
            self._s = np.concatenate([self._s, path.s_list[n_old:]])
            self._env = np.concatenate([self._env, np.zeros(n - n_old)])
            if n_old:  # the old end's own limit back (it stood for the end)
                self._vlim2[n_old - 1] = self._bend2[n_old - 1]
        self._end_limit()
        i0 = min(int(self._st[sc.PD_HINT]), n - 1)
        if self.joints is not None:
            self._arm_window(self.q7_m, i0)
        self._reach(i0, n)
