"""Forward and analytic inverse kinematics of the PUMA-scheme arm (SPEC sections 2-3).

Frames: everything here is in the arm's base frame O'x'y'z' (z' up, origin at the base
of joint 1), in metres and radians. Zero pose: upper arm and forearm horizontal along
+y', the joint-5 axis and the tool vector b along +z', the tool vector a along +y'.

Configuration K = (k1, k2, k3): k1 = 0 shoulder front, k1 = +1 or -1 shoulder back (the
sign is the direction of the pi turn that keeps q1 in [-pi, pi]; :func:`ik` accepts
either sign for "back"), k2 = sign of s3 (elbow), k3 = sign of q5 (wrist).

Documented choices at the singular poses (SPEC section 3):

- shoulder singular (wrist centre within ``SHOULDER_EPS_M`` of the z' axis): q1 is kept
  from ``q_prev`` when given, else :class:`ShoulderSingularityError`;
- wrist singular (``|sin q5| < WRIST_EPS``): q4 is kept from ``q_prev`` when given, else
  :class:`WristSingularityError`;
- out of reach (``|c3| > 1``): always :class:`UnreachableError`.

No NaN ever leaves :func:`ik`: the arccos argument of (4) is clipped to [-1, 1], and
(13)-(15) are evaluated in their equivalent atan2 forms (see :func:`_solve`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from control import ik_core
from control.errors import (
    InputError,
    ShoulderSingularityError,
    UnreachableError,
    WristSingularityError,
)
from control.fk_core import _fk_points, tool_frame

__all__ = [
    "ArmGeometry",
    "CONFIGURATIONS",
    "Pose",
    "SHOULDER_EPS_M",
    "UNIT_TOL",
    "WRIST_EPS",
    "check_config",
    "fk",
    "tool_frame",
    "ik",
    "ik_all",
]

SHOULDER_EPS_M = ik_core.SHOULDER_EPS_M
"""Wrist-centre distance from the z' axis below which q1 is undefined [m]."""
WRIST_EPS = ik_core.WRIST_EPS
"""|sin q5| below which q4 is undefined."""
UNIT_TOL = ik_core.UNIT_TOL
"""Tolerance on |a| = |b| = 1 and a . b = 0 for input tool frames."""
_UNIT_TOL2 = ik_core._UNIT_TOL2  # on |a|^2 - 1, the same tolerance to first order


CONFIGURATIONS: tuple[tuple[int, int, int], ...] = tuple(
    (k1, k2, k3) for k1 in (0, 1) for k2 in (1, -1) for k3 in (1, -1)
)
"""The eight configurations, k1 = 1 standing for "shoulder back" (either turn)."""


@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths of the PUMA-scheme arm [m].

    Args:
        L1: Height of the shoulder (joint-2 axis) above the base [m].
        L2: Upper arm, joint-2 axis to joint-3 axis [m].
        L3: Forearm along the wrist axis (L3~ of the RV-2FB-D scheme) [m].
        L4: Wrist centre to the tool centre point along a [m].
        d23: Offset of the forearm from the elbow, normal to the wrist axis [m]
            (0 for the plain scheme, 0.05 for the RV-2FB-D).
    """

    L1: float
    L2: float
    L3: float
    L4: float
    d23: float = 0.0
    L3e: float = field(init=False, repr=False)
    theta: float = field(init=False, repr=False)
    ik_array: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("L1", "L2", "L3", "L4", "d23"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(name, f"expected a finite length in metres, got {value!r}")
        for name in ("L2", "L3"):
            if getattr(self, name) <= 0.0:
                raise InputError(name, f"expected a positive length [m], got {getattr(self, name)}")
        if self.L4 < 0.0 or self.d23 < 0.0:
            raise InputError("L4/d23", "expected non-negative lengths [m]")
        # Effective forearm (20) and its angle to the wrist axis.
        object.__setattr__(self, "L3e", math.hypot(self.d23, self.L3))
        object.__setattr__(self, "theta", math.atan2(self.d23, self.L3))
        # The compiled core's constants of this arm (control.core's G)
        G = ik_core.geometry_array(self.L1, self.L2, self.L3, self.L4, self.d23)
        object.__setattr__(self, "ik_array", G)

    @property
    def reach_m(self) -> float:
        """Largest shoulder-to-wrist-centre distance, L2 + L3e [m]."""
        return self.L2 + self.L3e


@dataclass(frozen=True)
class Pose:
    """Result of :func:`fk`, every vector of shape (3,) in the base frame.

    Attributes:
        r: Tool centre point [m].
        a: Approach vector (along the joint-6 axis).
        b: Second tool vector, in the flange plane, normal to a.
        wrist: Wrist centre R [m].
        elbow: Elbow W (joint-3 axis) [m].
    """

    r: np.ndarray
    a: np.ndarray
    b: np.ndarray
    wrist: np.ndarray
    elbow: np.ndarray


def fk(geom: ArmGeometry, q: Sequence[float]) -> Pose:
    """Forward kinematics of SPEC section 2.

    Args:
        geom: Link lengths.
        q: Joint angles q1..q6 [rad], shape (6,).

    Returns:
        The tool frame, wrist centre and elbow in the base frame.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (6,):
        raise InputError("q", f"expected 6 joint angles, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError("q", f"expected finite joint angles, got {q.tolist()}")
    out = _fk_points(geom.L1, geom.L2, geom.L3, geom.L4, geom.d23, q)
    return Pose(r=out[0], a=out[1], b=out[2], wrist=out[3], elbow=out[4])


def check_config(config: Sequence[int]) -> tuple[int, int, int]:
    """Return ``config`` as a tuple (k1, k2, k3), or raise :class:`InputError`."""
    try:
        k1, k2, k3 = (int(k) for k in config)
    except (TypeError, ValueError) as e:
        raise InputError("config", f"expected three integers (k1, k2, k3), got {config!r}") from e
    if k1 not in (-1, 0, 1) or k2 not in (-1, 1) or k3 not in (-1, 1):
        raise InputError(
            "config", f"expected k1 in {{0, 1, -1}} and k2, k3 in {{1, -1}}, got {config!r}"
        )
    return k1, k2, k3


_empty = np.empty  # (ik's one allocation, without the attribute look-up)
_ik_one = ik_core.ik_one
_NOT_CLEAN = ~ik_core.DEGENERATE  # the flags of a solve that gives no pose (or -1: not run)
_CODES = {  # each configuration's code in control.ik_core.ik_one
    (k1, k2, k3): ik_core.config_code(k1, k2, k3)
    for k1 in (-1, 0, 1)
    for k2 in (1, -1)
    for k3 in (1, -1)
}


def _vec3(name: str, v: object) -> list[float]:
    if isinstance(v, np.ndarray) and v.shape != (3,):
        raise InputError(name, f"expected a vector of shape (3,), got shape {v.shape}")
    try:
        out = [float(c) for c in v]  # type: ignore[union-attr]
    except (TypeError, ValueError) as e:
        raise InputError(name, f"expected a vector of three numbers, got {v!r}") from e
    if len(out) != 3:
        raise InputError(name, f"expected a vector of three numbers, got {len(out)}")
    return out


def _check_frame(r: object, a: object, b: object) -> list[float]:
    """r, a, b as nine floats, or :class:`InputError` naming what is wrong."""
    try:  # the common case, three float arrays of shape (3,), at the least cost
        rx, ry, rz = r.tolist()  # type: ignore[attr-defined]
        ax, ay, az = a.tolist()  # type: ignore[attr-defined]
        bx, by, bz = b.tolist()  # type: ignore[attr-defined]
        frame = [rx, ry, rz, ax, ay, az, bx, by, bz]
        finite = math.isfinite(rx + ry + rz + ax + ay + az + bx + by + bz)
    except (AttributeError, TypeError, ValueError):
        frame = _vec3("r", r) + _vec3("a", a) + _vec3("b", b)
        rx, ry, rz, ax, ay, az, bx, by, bz = frame
        finite = math.isfinite(rx + ry + rz + ax + ay + az + bx + by + bz)
    if not finite:
        for name, v in (("r", r), ("a", a), ("b", b)):
            c = _vec3(name, v)
            if not all(math.isfinite(x) for x in c):
                raise InputError(name, f"expected finite components, got {c}")
    na2 = ax * ax + ay * ay + az * az - 1.0
    if not -_UNIT_TOL2 < na2 < _UNIT_TOL2:
        raise InputError("a", f"expected a unit vector, got |a| = {math.sqrt(na2 + 1.0):.9g}")
    nb2 = bx * bx + by * by + bz * bz - 1.0
    if not -_UNIT_TOL2 < nb2 < _UNIT_TOL2:
        raise InputError("b", f"expected a unit vector, got |b| = {math.sqrt(nb2 + 1.0):.9g}")
    dot = ax * bx + ay * by + az * bz
    if not -UNIT_TOL < dot < UNIT_TOL:
        raise InputError("a, b", f"expected orthogonal tool vectors, got a . b = {dot:.9g}")
    return frame


def _solve(
    geom: ArmGeometry,
    rx: float,
    ry: float,
    rz: float,
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    k1: int,
    k2: int,
    k3: int,
    q1_prev: float | None,
    q4_prev: float | None,
) -> tuple[float, float, float, float, float, float, int, float]:
    """The IK on plain floats: q1..q6, the actual sign of k1 (0, +1 or -1) and the wrist
    centre's distance from the z' axis [m] (the rho of J2); the compiled
    :func:`control.ik_core.solve`, its flags raised as the project's errors."""
    out = np.empty(ik_core.N_SOLVE)
    has_prev = q1_prev is not None
    flags = ik_core.solve(
        geom.ik_array, np.array((rx, ry, rz)), np.array((ax, ay, az)), np.array((bx, by, bz)),
        k1, k2, k3, q1_prev if has_prev else 0.0, q4_prev if has_prev else 0.0, has_prev, out,
    )  # fmt: skip
    if flags:
        _raise(flags, out, geom)
    q1, q2, q3, q4, q5, q6, k1_turn, rho, _ = out.tolist()
    return q1, q2, q3, q4, q5, q6, int(k1_turn), rho


def _raise(flags: int, out: np.ndarray, geom: ArmGeometry) -> None:
    """The error a solve's flags name (in the order the formulas meet them)."""
    err = float(out[ik_core.O_ERR])
    if flags & ik_core.BAD_FRAME:
        raise InputError("r, a, b", "expected finite r and orthonormal a, b")
    if flags & ik_core.SHOULDER:
        raise ShoulderSingularityError(err)
    if flags & ik_core.UNREACHABLE:
        raise UnreachableError(err, abs(geom.L2 - geom.L3e), geom.L2 + geom.L3e)
    if flags & ik_core.WRIST:
        raise WristSingularityError(err)


def ik(
    geom: ArmGeometry,
    r: Sequence[float],
    a: Sequence[float],
    b: Sequence[float],
    config: Sequence[int],
    q_prev: Sequence[float] | None = None,
) -> np.ndarray:
    """Analytic inverse kinematics for one configuration (SPEC section 3).

    Args:
        geom: Link lengths.
        r: Tool centre point in the base frame [m], shape (3,).
        a: Approach unit vector, shape (3,).
        b: Second tool unit vector, orthogonal to a, shape (3,).
        config: K = (k1, k2, k3).
        q_prev: Previous joint angles [rad]; used only at a singular pose, to keep q1
            (shoulder) or q4 (wrist).

    Returns:
        q1..q6 [rad], shape (6,), each in [-pi, pi].

    Raises:
        InputError: r, a, b or config malformed (wrong shape, NaN, not orthonormal).
        UnreachableError: the wrist centre is out of reach.
        ShoulderSingularityError, WristSingularityError: singular pose, no q_prev.
    """
    try:
        code = _CODES[config]
    except (KeyError, TypeError):  # not a tuple K: made one, or refused
        code = _CODES[check_config(config)]
    q = _empty(6)
    if q_prev is not None:
        qp = np.asarray(q_prev, dtype=float)
        if qp.shape != (6,) or not np.all(np.isfinite(qp)):
            raise InputError("q_prev", f"expected 6 finite joint angles, got {q_prev!r}")
        q[0], q[3] = qp[0], qp[3]
        code |= ik_core.HAS_PREV
    G = geom.ik_array
    try:  # the common case, three float64 vectors (the kernel checks their shape)
        flags = _ik_one(G, r, a, b, code, q)
    except TypeError:  # not float64 vectors: made so below, or refused
        flags = -1
    if flags & _NOT_CLEAN:  # (one test in the common case: a pose, singular or not)
        if flags == -1 or flags & ik_core.BAD_FRAME:
            f = _check_frame(r, a, b)  # raises, naming what is wrong
            r, a, b = np.array(f[0:3]), np.array(f[3:6]), np.array(f[6:9])
            flags = _ik_one(G, r, a, b, code, q)
        if flags & _NOT_CLEAN:  # the solve once more, for the value the error is about
            out = np.empty(ik_core.N_SOLVE)
            k1, k2, k3 = check_config(config)
            q1p, q4p = (float(qp[0]), float(qp[3])) if q_prev is not None else (0.0, 0.0)
            ik_core.solve(G, r, a, b, k1, k2, k3, q1p, q4p, q_prev is not None, out)
            _raise(flags, out, geom)
    return q


def ik_all(
    geom: ArmGeometry, r: Sequence[float], a: Sequence[float], b: Sequence[float]
) -> dict[tuple[int, int, int], np.ndarray]:
    """Every configuration's solution of a pose.

    Returns:
        A dict from K = (k1, k2, k3) to q1..q6 [rad]; k1 is 0 (front) or the actual
        sign of the back solution's pi turn (+1 or -1), as in the paper's (2). Empty
        when the pose is out of reach. Configurations that are singular at this pose
        are left out.

    Raises:
        InputError: r, a or b malformed.
    """
    f = _check_frame(r, a, b)
    r_, a_, b_ = np.array(f[0:3]), np.array(f[3:6]), np.array(f[6:9])
    out: dict[tuple[int, int, int], np.ndarray] = {}
    sol = np.empty(ik_core.N_SOLVE)
    for k1, k2, k3 in CONFIGURATIONS:
        flags = ik_core.solve(geom.ik_array, r_, a_, b_, k1, k2, k3, 0.0, 0.0, False, sol)
        if flags & ik_core.SHOULDER:
            continue
        if flags & ik_core.UNREACHABLE:
            return {}
        if flags & ik_core.WRIST:
            continue
        out[(int(sol[ik_core.O_K1]), k2, k3)] = sol[:6].copy()
    return out
