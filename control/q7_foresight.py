"""What a q7 plan cannot avoid: the events its best schedule still meets, named.

The plan's programme (:mod:`control.q7_plan`) marks a node where an event would begin
(a joint at its limit, a singularity entered, a joint wrapping or flipping between two
stations) with :data:`control.q7_programme.EVENT`'s headroom, and one where the arm has
no pose with :data:`control.q7_headroom.BLOCKED`'s; it takes such a node only when no
way through the axis's range and limits avoids it. Here each stretch of stations where
the plan's own q7 lies on such nodes becomes one :class:`Foreseen`: the event the
detector (:mod:`control.events`) will report there, its joint, and where and when on the
plan. Pure math: the caller says it, and tries a faster axis to tell whether one would
have avoided it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from control.cycle import AxisScheme
from control.errors import TwincellError
from control.events import Event, EventSettings
from control.indicators import indicator_function
from control.kinematics import ArmGeometry, ik
from control.limits import JointLimits
from control.q7_headroom import BLOCKED
from control.q7_plan import Q7Plan
from control.q7_programme import EVENT

__all__ = ["FORESEEABLE", "Foreseen", "foreseen_events", "unannounced"]

_WITHIN_S = 2.0  # a foretelling expected this near the event's time counts [s]
_STEP_RAD = 0.5 * math.pi  # a joint's step between stations that is no motion (as the grid's)


@dataclass(frozen=True)
class Foreseen:
    """One event a plan meets: the detector's kind (``joint_limit``, ``jump``,
    ``shoulder_singularity``, ``wrist_singularity``, ``boundary``), its joint (1..7, or
    None), the arc length [m] and the plan's time [s] of its first station, q7 there [m],
    and what was found (in words)."""

    kind: str
    joint: int | None
    s_m: float
    t_s: float
    q7_m: float
    what: str


def foreseen_events(
    geom: ArmGeometry,
    limits: JointLimits,
    config: tuple[int, int, int],
    scheme: AxisScheme,
    plan: Q7Plan,
    r: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    events: EventSettings | None = None,
) -> list[Foreseen]:
    """The events ``plan`` meets (its stations' poses ``r``, ``a``, ``b`` (K, 3) in the
    path frame), one per stretch of stations on event nodes, in the plan's order."""
    ev = events or EventSettings()
    values = indicator_function(geom, limits)
    center, half = limits.center, limits.half_range
    span = min(top - bottom for bottom, top in zip(limits.lower, limits.upper, strict=True))
    limit_level = 1.0 - 2.0 * ev.limit_tol_rad / span  # (the grid's J1 level)
    rb = scheme.to_base(np.asarray(r, dtype=float), 0.0)
    ab, bb = scheme.rotate(np.asarray(a, dtype=float)), scheme.rotate(np.asarray(b, dtype=float))
    shift = scheme.sign * np.asarray(scheme.direction, dtype=float)
    out: list[Foreseen] = []
    q_before: np.ndarray | None = None
    flagged_before = False
    for k in range(len(plan.s_m)):
        q7 = float(plan.q7_m[k])
        try:
            q = ik(geom, rb[k] + q7 * shift, ab[k], bb[k], config, q_before)
        except TwincellError:
            q = None
        h = float(plan.headroom[k])
        flagged = h <= EVENT
        if flagged and not flagged_before:
            named = _name(h, q, q_before, q7, values, center, half, limit_level, ev)
            if named is not None:
                kind, joint, what = named
                out.append(Foreseen(kind, joint, float(plan.s_m[k]), float(plan.t_s[k]), q7, what))
        flagged_before = flagged
        q_before = q
    return out


def _name(h, q, q_before, q7, values, center, half, limit_level, ev):
    """The kind, joint and words of the event at a station with headroom ``h``, the arm's
    pose there ``q`` (None: none) and at the station before ``q_before``."""
    if h <= 0.5 * BLOCKED or q is None:
        return "boundary", None, f"no pose for the arm at q7 = {q7:+.4f} m"
    j1, j2, j3, _ = values(q, q7)
    if j1 >= limit_level:
        worst = [abs(q[i] - center[i]) / half[i] for i in range(6)]
        worst.append(abs(q7 - center[6]) / half[6])
        i = int(np.argmax(worst))
        v = q7 if i == 6 else float(q[i])
        return "joint_limit", i + 1, f"q{i + 1} at its limit ({v:+.4f})"
    if j2 >= ev.shoulder_J2:
        return "shoulder_singularity", None, f"J2 = {j2:.4f}"
    if j3 >= ev.wrist_J3:
        return "wrist_singularity", None, f"J3 = {j3:.4f}, q5 = {q[4]:+.4f}"
    if q_before is not None:
        steps = np.abs(np.asarray(q) - np.asarray(q_before))
        i = int(np.argmax(steps))
        if steps[i] > _STEP_RAD:
            if steps[i] > math.pi:  # (through +-pi: the detector's wrap, a joint_limit)
                return "joint_limit", i + 1, f"q{i + 1} wraps from one limit to the other"
            return "jump", i + 1, f"q{i + 1} steps {steps[i]:.3f} rad between two stations"
    return None  # (a wrap between neighbouring nodes the plan crossed: not at a station)


FORESEEABLE = ("joint_limit", "jump", "shoulder_singularity", "wrist_singularity", "boundary")
"""The detector's kinds a plan can foresee (:func:`unannounced` judges these)."""


def unannounced(events: Sequence[Event], lead_s: float = 0.5) -> list[Event]:
    """The events of ``events`` (a case's, in order) of a foreseeable kind that no
    ``plan_predicts`` told at least ``lead_s`` before: of the same kind (a wrap through
    +-pi is a joint_limit and a jump of that joint at once: either names it) and joint,
    expected within :data:`_WITHIN_S` of when it came, or a quarter of the time it was
    told ahead (a plan times the path by the tool's speed envelope; the tool's own run
    differs by its ramps and the guard's moves)."""
    told = [e for e in events if e.kind == "plan_predicts"]
    out = []
    for e in events:
        if e.kind not in FORESEEABLE:
            continue
        kinds = {e.kind} | ({"joint_limit", "jump"} if e.kind in ("joint_limit", "jump") else set())
        if not any(
            p.predicts in kinds
            and p.joint == e.joint
            and p.time_s <= e.time_s - lead_s
            and p.at_s is not None
            and abs(p.at_s - e.time_s) <= max(_WITHIN_S, 0.25 * (e.time_s - p.time_s))
            for p in told
        ):
            out.append(e)
    return out
