"""The redundant axis planned ahead over the stretch of path the program device knows
(beyond the paper, which has only the relay of SPEC section 5).

The relay reacts: it moves q7 once a margin has crossed its threshold, at the constant
v7, the way that helps one dq7 away. Over a known stretch the axis can instead be
planned: start early and slowly, choose the direction that serves the whole rest, and
keep the margins under their thresholds altogether.

The plan is a dynamic programme over stations evenly spaced in time along the stretch
(the program device's speed envelope gives the time at each arc length), a grid of q7
through the axis's range, and q7's velocity. Between two stations q7 moves with
constant acceleration, so the plan is a piecewise quadratic q7(t) whose speed and
acceleration never pass the drive's limits; positions fall on the grid at every station
(the velocity's step is two grid steps a station: a station's travel is the sum of the
velocities at its two ends). At each node the margin m = max_i (J_i - J_ith) is the
indicators' of the compiled ``ik_batch`` (SPEC sections 3 and 4); the headroom is -m.

The objective, in this order:

1. the worst headroom on the way, counted up to ``cap`` (max-min: the margins below
   their thresholds by at least ``cap`` where the range allows; where it does not, the
   least overshoot);
2. among the ways that keep it, the least headroom short of ``cap`` summed over the
   stations (a station that cannot have ``cap`` has as much as it can: the worst alone
   would leave every other station free to sink to it);
3. the least q7 travel, each start from rest and each reversal counted as
   ``reversal_m`` of travel besides (fewest reversals).

The plan ends at rest where the known stretch ends (the relay can act on what comes
next), and is at rest over its last station's stretch already (the tool may reach the
end sooner than the whole station's time the plan gives it: q7 must not hurry then).
Replanning runs where a stretch of path is prepared, never in the control period; a
period reads the plan at its arc length (:func:`plan_step`), so that a slowdown round a
bend keeps the axis in step, within the drive's speed and acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import float64 as f8
from numba import int64 as i8
from numba import njit, types

from control.cycle import AxisScheme
from control.errors import InputError
from control.events import EventSettings
from control.indicators import Thresholds
from control.kinematics import ArmGeometry
from control.limits import JointLimits
from control.q7_headroom import headroom_grid
from control.q7_programme import PlanWork, programme

__all__ = [
    "PLAN_EMPTY",
    "AxisLimits",
    "PlanGrid",
    "Q7Plan",
    "plan_at",
    "plan_margin",
    "plan_step",
    "plan_grid",
    "plan_q7",
    "stations",
]


@dataclass(frozen=True)
class AxisLimits:
    """The q7 drive's limits the plan keeps: its range [m], its speed [m/s] (the relay's
    v7, at most) and its acceleration [m/s^2]."""

    q7_min_m: float
    q7_max_m: float
    speed_m_s: float
    accel_m_s2: float

    def __post_init__(self) -> None:
        if not self.q7_min_m < self.q7_max_m:
            raise InputError(
                "q7 range", f"expected min < max, got {self.q7_min_m}, {self.q7_max_m}"
            )
        for name in ("speed_m_s", "accel_m_s2"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise InputError(name, f"expected a positive finite value, got {v}")


@dataclass(frozen=True)
class PlanGrid:
    """The programme's discretisation: ``tau_s`` between stations, ``h_m`` between q7
    nodes, velocities in steps of ``2 h / tau`` up to ``speeds`` of them, accelerations
    up to ``accels`` steps a station."""

    tau_s: float
    h_m: float
    speeds: int
    accels: int

    @property
    def dv_m_s(self) -> float:
        return 2.0 * self.h_m / self.tau_s


def plan_grid(axis: AxisLimits, nodes: int = 1000, speeds: int = 4) -> PlanGrid:
    """A grid of about ``nodes`` q7 nodes over the range with at least ``speeds`` velocity
    steps up to the drive's speed: the stations' spacing follows (the axis crosses its
    range at full speed in ``nodes / (2 speeds)`` stations). More steps where one
    velocity step a station would pass the drive's acceleration (a slow drive's: the
    spacing then grows until it does not)."""
    if nodes < 2 or speeds < 1:
        raise InputError("plan grid", f"expected nodes >= 2, speeds >= 1, got {nodes}, {speeds}")
    span = axis.q7_max_m - axis.q7_min_m
    h = span / nodes
    # one step 2 h / tau a station of tau = 2 U h / v within a: U >= v / sqrt(2 h a)
    least = axis.speed_m_s / math.sqrt(2.0 * h * axis.accel_m_s2)
    speeds = max(speeds, int(math.ceil(least - 1e-9)))
    tau = 2.0 * speeds * h / axis.speed_m_s
    accels = max(1, int(math.floor(axis.accel_m_s2 * tau * tau / (2.0 * h) + 1e-9)))
    return PlanGrid(tau_s=tau, h_m=h, speeds=speeds, accels=accels)


def stations(
    s_m: np.ndarray, speed_m_s: np.ndarray, tau_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stations along a stretch sampled at arc lengths ``s_m`` (N,) where the tool
    goes at ``speed_m_s`` (N,) (the program device's envelope), every ``tau_s`` from the
    first sample: their arc lengths, the index of the sample nearest each (its pose), and
    their times [s]. The last station is a whole ``tau_s`` after the one before, at the
    stretch's end (the tool may get there sooner: q7 keeps its limits either way)."""
    s = np.asarray(s_m, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    if s.ndim != 1 or s.shape != v.shape or len(s) < 1:
        raise InputError("stations", f"expected two equal 1-D arrays, got {s.shape}, {v.shape}")
    # (uniform acceleration between samples: from rest too)
    ds = np.diff(s)
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / np.maximum(v[1:] + v[:-1], 1e-9))])
    n = max(1, int(math.ceil(t[-1] / tau_s - 1e-9)))
    marks = tau_s * np.arange(n + 1)
    at = np.interp(marks, t, s)
    at[-1] = s[-1]
    idx = np.clip(np.searchsorted(s, at), 0, len(s) - 1)
    before = np.clip(idx - 1, 0, len(s) - 1)
    idx = np.where(np.abs(s[before] - at) < np.abs(s[idx] - at), before, idx)
    if len(s) == 1:
        return at[:1], idx[:1], marks[:1]
    return at, idx, marks


@dataclass(frozen=True)
class Q7Plan:
    """q7 over a known stretch: at each station its arc length, time from the plan's
    start, q7 and q7's velocity; between stations constant acceleration.

    Attributes:
        s_m, t_s, q7_m, v_m_s: The stations (K,).
        headroom: -m at each station at the plan's q7 (K,).
        grid: The discretisation it was planned on.
    """

    s_m: np.ndarray
    t_s: np.ndarray
    q7_m: np.ndarray
    v_m_s: np.ndarray
    headroom: np.ndarray
    grid: PlanGrid

    @property
    def worst_headroom(self) -> float:
        """The least of :attr:`headroom` (negative: a threshold crossed)."""
        return float(self.headroom.min())

    @property
    def travel_m(self) -> float:
        """q7's travel over the plan [m]."""
        return float(np.abs(np.diff(self.q7_m)).sum())

    @property
    def reversals(self) -> int:
        """q7's changes of direction over the plan."""
        dirs = np.sign(np.diff(self.q7_m))
        moving = dirs[dirs != 0]
        return int(np.count_nonzero(np.diff(moving))) if len(moving) > 1 else 0

    def then(self, keep: int, new: Q7Plan) -> Q7Plan:
        """This plan's first ``keep`` stations, then ``new`` (which starts at this plan's
        station ``keep``, in its state: on the same grid)."""

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(self, name)[:keep], getattr(new, name)])

        return Q7Plan(
            s_m=cat("s_m"),
            t_s=cat("t_s"),
            q7_m=cat("q7_m"),
            v_m_s=cat("v_m_s"),
            headroom=cat("headroom"),
            grid=new.grid,
        )

    def table(
        self, axis: AxisLimits, guard_margin: float = 0.02, v_now_m_s: float = 0.0
    ) -> np.ndarray:
        """The plan as the control period reads it (:func:`plan_at`), (K + 1, 6): a head
        row (the stations; the state the period keeps: suspended, then q7's velocity
        now [m/s]; ``guard_margin``: how far over the plan's own margin, or over 0 where
        it is below, a measured margin takes the guard; the drive's speed and
        acceleration, which the period's step keeps), then each station's s, t, q7, v
        and the plan's margin (-headroom)."""
        out = np.zeros((len(self.s_m) + 1, 6))
        out[0, :] = [len(self.s_m), 0.0, guard_margin, v_now_m_s, axis.speed_m_s, axis.accel_m_s2]
        out[1:, :5] = np.column_stack([self.s_m, self.t_s, self.q7_m, self.v_m_s, -self.headroom])
        return out

    def at_t(self, t_s: float) -> float:
        """q7 at time ``t_s`` from the plan's start (held before and after)."""
        t = self.t_s
        if t_s <= t[0]:
            return float(self.q7_m[0])
        if t_s >= t[-1]:
            return float(self.q7_m[-1])
        k = int(np.searchsorted(t, t_s, side="right")) - 1
        dt = t[k + 1] - t[k]
        a = (self.v_m_s[k + 1] - self.v_m_s[k]) / dt
        x = t_s - t[k]
        return float(self.q7_m[k] + self.v_m_s[k] * x + 0.5 * a * x * x)


PLAN_EMPTY = np.zeros((1, 6))
"""No plan (the relay's case): :func:`plan_at`'s table of no stations."""


@njit(i8(types.Array(f8, 2, "A", readonly=True), f8), cache=True, nogil=True)
def _row_before(table, s_m):  # pragma: no cover (compiled)
    """The table's row of the last station at or before ``s_m``, strictly inside the
    stations' span (the caller has taken the ends)."""
    lo, hi = 1, int(table[0, 0])
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if table[mid, 0] <= s_m:
            lo = mid
        else:
            hi = mid
    return lo


@njit(f8(types.Array(f8, 2, "A", readonly=True), f8), cache=True, nogil=True)
def plan_margin(table, s_m):  # pragma: no cover (compiled)
    """The plan's own margin where the tool is at ``s_m`` (the larger of the two stations'
    about it: between them the margin is not known)."""
    K = int(table[0, 0])
    if s_m <= table[1, 0]:
        return table[1, 4]
    if s_m >= table[K, 0]:
        return table[K, 4]
    lo = _row_before(table, s_m)
    return max(table[lo, 4], table[lo + 1, 4])


@njit(types.UniTuple(f8, 2)(types.Array(f8, 2, "A", readonly=True), f8), cache=True, nogil=True)
def _plan_state(table, s_m):  # pragma: no cover (compiled)
    """q7 [m] and its velocity in the plan's time [m/s] where the tool is at ``s_m``."""
    K = int(table[0, 0])
    if s_m <= table[1, 0]:
        k, x = 0, 0.0
    elif s_m >= table[K, 0]:
        return table[K, 2], 0.0
    else:
        lo = _row_before(table, s_m)
        k = lo - 1
        s0, s1 = table[lo, 0], table[lo + 1, 0]
        f = (s_m - s0) / (s1 - s0) if s1 > s0 else 0.0
        x = f * (table[lo + 1, 1] - table[lo, 1])
    row, nxt = table[k + 1], table[min(k + 2, K)]
    dt = nxt[1] - row[1]
    a = (nxt[3] - row[3]) / dt if dt > 0.0 else 0.0
    return row[2] + row[3] * x + 0.5 * a * x * x, row[3] + a * x


@njit(f8(types.Array(f8, 2, "A", readonly=True), f8), cache=True, nogil=True)
def plan_at(table, s_m):  # pragma: no cover (compiled)
    """q7 [m] of the plan ``table`` (:meth:`Q7Plan.table`) where the tool is at ``s_m``:
    the plan's time there (linear between the stations' arc lengths, so that q7 keeps in
    step with the tool), and :meth:`Q7Plan.at_t` at that time."""
    return _plan_state(table, s_m)[0]


@njit(f8(types.Array(f8, 2, "A"), f8, f8, f8), cache=True, nogil=True)
def plan_step(table, s_m, q7_ref_m, dt_s):  # pragma: no cover (compiled)
    """q7's next reference from the plan ``table`` where the tool is at ``s_m``, a step
    of ``dt_s`` from ``q7_ref_m`` within the drive's speed and acceleration (the table's
    head keeps the velocity): the plan's q7 there where the reference is on the plan;
    where it is off it (the tool ran ahead of the plan's timing within a station, or the
    plan began from another state), back onto it at the plan's velocity plus what can
    still be braked in the distance left at half the acceleration (sqrt(a e): it closes
    without overshooting)."""
    q, vq = _plan_state(table, s_m)
    v_last, vmax, amax = table[0, 3], table[0, 4], table[0, 5]
    e = q - q7_ref_m - vq * dt_s  # (off the plan after a step at its velocity)
    close = min(abs(e) / dt_s, math.sqrt(amax * abs(e)))  # (braking at half the limit)
    v = vq + close if e >= 0.0 else vq - close
    v = min(max(v, v_last - amax * dt_s), v_last + amax * dt_s)
    v = min(max(v, -vmax), vmax)
    table[0, 3] = v
    return q7_ref_m + v * dt_s


def plan_q7(
    geom: ArmGeometry,
    limits: JointLimits,
    config: tuple[int, int, int],
    thresholds: Thresholds,
    scheme: AxisScheme,
    s_m: np.ndarray,
    r: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    t_s: np.ndarray,
    q7_start_m: float,
    axis: AxisLimits,
    grid: PlanGrid,
    v_start_m_s: float = 0.0,
    cap: float = 0.0,
    reversal_m: float = 0.005,
    events: EventSettings | None = None,
    work: PlanWork | None = None,
) -> Q7Plan:
    """The plan over stations at arc lengths ``s_m`` (K,), poses ``r``, ``a``, ``b``
    (K, 3) in the path frame, times ``t_s`` (K,) spaced ``grid.tau_s`` (the last may be
    nearer), from q7 = ``q7_start_m`` moving at ``v_start_m_s``; ``work``: the tables a
    planner keeps from plan to plan (:class:`control.q7_programme.PlanWork`).

    Raises:
        InputError: a start outside the range, stations that do not match.
    """
    s_m, t_s = np.asarray(s_m, dtype=float), np.asarray(t_s, dtype=float)
    K = len(s_m)
    if K < 1 or t_s.shape != (K,) or np.shape(r) != (K, 3):
        raise InputError(
            "stations", f"expected K stations, got {s_m.shape}, {t_s.shape}, {np.shape(r)}"
        )
    if not axis.q7_min_m - 1e-12 <= q7_start_m <= axis.q7_max_m + 1e-12:
        raise InputError(
            "q7_start_m", f"{q7_start_m} is outside [{axis.q7_min_m}, {axis.q7_max_m}]"
        )
    h = grid.h_m
    # the grid through the start, within the range
    below = int(math.floor((q7_start_m - axis.q7_min_m) / h + 1e-9))
    above = int(math.floor((axis.q7_max_m - q7_start_m) / h + 1e-9))
    nodes = q7_start_m + h * np.arange(-below, above + 1)
    reach = (below, 2 * grid.speeds)  # (a station's travel: two velocities' steps at most)
    H, wraps = headroom_grid(
        geom, limits, config, thresholds, scheme, r, a, b, nodes, events, reach
    )
    u0 = int(round(v_start_m_s / grid.dv_m_s))
    u0 = max(-grid.speeds, min(grid.speeds, u0))
    Hc, U, A = np.minimum(H, cap), grid.speeds, grid.accels
    j, u, ok = programme(Hc, below, u0, U, A, reversal_m / h, wraps=wraps, work=work)
    if not ok:  # (no way to rest by the end: the best that keeps moving)
        j, u, ok = programme(Hc, below, u0, U, A, reversal_m / h, False, wraps, work)
    q7 = nodes[j]
    v = u * grid.dv_m_s
    return Q7Plan(s_m=s_m, t_s=t_s, q7_m=q7, v_m_s=v, headroom=H[np.arange(K), j], grid=grid)
