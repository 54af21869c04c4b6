"""Vectorised analytic IK: one configuration, many poses, in numpy.

The same formulas as :func:`control.kinematics.ik` (SPEC section 3) on arrays, for
choosing configurations and scanning paths. Singular and unreachable poses do not raise:
they are flagged, and their rows hold zeros, never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from control.errors import InputError
from control.kinematics import (
    SHOULDER_EPS_M,
    UNIT_TOL,
    WRIST_EPS,
    ArmGeometry,
    check_config,
)

__all__ = ["BatchIK", "ik_batch"]


@dataclass(frozen=True)
class BatchIK:
    """Result of :func:`ik_batch` for N poses.

    Attributes:
        q: Joint angles q1..q6 [rad], shape (N, 6); rows that are not ``valid`` are 0.
        reachable: Shape (N,), False where the wrist centre is out of reach.
        shoulder_singular: Shape (N,), True where q1 is undefined (R on the z' axis).
        wrist_singular: Shape (N,), True where q4 is undefined (q5 = 0).
    """

    q: np.ndarray
    reachable: np.ndarray
    shoulder_singular: np.ndarray
    wrist_singular: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Shape (N,), True where the row of ``q`` is a unique solution."""
        return self.reachable & ~self.shoulder_singular & ~self.wrist_singular


def _check_batch(name: str, v: object) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(name, f"expected an array of shape (N, 3), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise InputError(name, f"expected finite components, row {bad} is {arr[bad].tolist()}")
    return arr


def _check_poses(r: object, a: object, b: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r, a, b as (N, 3) float arrays of the same shape, a and b orthonormal row by row."""
    r, a, b = _check_batch("r", r), _check_batch("a", a), _check_batch("b", b)
    if not (r.shape == a.shape == b.shape):
        raise InputError("r, a, b", f"shapes differ: {r.shape}, {a.shape}, {b.shape}")
    for name, v in (("a", a), ("b", b)):
        norm2_err = np.abs(np.einsum("ij,ij->i", v, v) - 1.0)
        if np.any(norm2_err > 2.0 * UNIT_TOL):
            bad = int(np.argmax(norm2_err))
            norm = float(np.linalg.norm(v[bad]))
            raise InputError(name, f"expected unit vectors, row {bad} has norm {norm:.9g}")
    dot = np.einsum("ij,ij->i", a, b)
    if np.any(np.abs(dot) > UNIT_TOL):
        bad = int(np.argmax(np.abs(dot)))
        raise InputError(
            "a, b", f"expected orthogonal vectors, row {bad} has a . b = {dot[bad]:.9g}"
        )
    return r, a, b


def ik_batch(
    geom: ArmGeometry, r: np.ndarray, a: np.ndarray, b: np.ndarray, config: tuple[int, int, int]
) -> BatchIK:
    """Inverse kinematics of N poses for one configuration.

    Args:
        geom: Link lengths.
        r: Tool centre points in the base frame [m], shape (N, 3).
        a: Approach unit vectors, shape (N, 3).
        b: Second tool unit vectors, orthogonal to a, shape (N, 3).
        config: K = (k1, k2, k3).

    Raises:
        InputError: arrays of the wrong shape, non-finite, or not orthonormal frames.
    """
    k1, k2, k3 = check_config(config)
    r, a, b = _check_poses(r, a, b)

    # Contiguous columns: the arithmetic below runs about a third faster on them. The
    # formulas are those of control.kinematics._solve (signed radial coordinate rs,
    # q2 from one arctan2, q2 + q3 from the forearm's direction), on arrays.
    ax, ay, az = np.ascontiguousarray(a.T)
    bx, by, bz = np.ascontiguousarray(b.T)
    Rx, Ry, Rz = np.ascontiguousarray((r - geom.L4 * a).T)
    rho = np.sqrt(Rx * Rx + Ry * Ry)
    shoulder = rho < SHOULDER_EPS_M
    inv_rho = 1.0 / np.where(shoulder, 1.0, rho)
    q1 = -np.arctan2(Rx, Ry)
    s1, c1 = -Rx * inv_rho, Ry * inv_rho
    rs = rho
    if k1:
        q1 = np.where(q1 <= 0.0, q1 + np.pi, q1 - np.pi)
        s1, c1, rs = -s1, -c1, -rho
    h = Rz - geom.L1
    L2, L3e = geom.L2, geom.L3e
    d2 = rs * rs + h * h
    c3 = (d2 - (L2 * L2 + L3e * L3e)) * (0.5 / (L2 * L3e))
    reachable = np.abs(c3) <= 1.0 + 1e-12
    c3 = np.clip(c3, -1.0, 1.0)
    s3 = k2 * np.sqrt(1.0 - c3 * c3)
    q3 = np.arctan2(s3, c3) - geom.theta
    q3 = np.where(q3 < -np.pi, q3 + 2.0 * np.pi, q3)
    X = L2 + L3e * c3
    Y = L3e * s3
    d2c2 = rs * X + h * Y
    d2s2 = h * X - rs * Y
    q2 = np.arctan2(d2s2, d2c2)
    inv_d2 = 1.0 / np.where(d2 > 0.0, d2, 1.0)
    fr = rs - L2 * d2c2 * inv_d2
    fz = h - L2 * d2s2 * inv_d2
    ct, st = np.cos(geom.theta) / L3e, np.sin(geom.theta) / L3e
    c23 = fr * ct + fz * st
    s23 = fz * ct - fr * st
    a_e2 = ax * c1 + ay * s1
    a_r = ay * c1 - ax * s1
    a_f = a_r * c23 + az * s23
    a_n = az * c23 - a_r * s23
    s5_abs = np.sqrt(a_e2 * a_e2 + a_n * a_n)
    wrist = s5_abs < WRIST_EPS
    q5 = k3 * np.arctan2(s5_abs, a_f)
    inv_s5 = k3 / np.where(wrist, 1.0, s5_abs)
    s4, c4 = a_n * inv_s5, -a_e2 * inv_s5
    q4 = np.arctan2(s4, c4)
    b_e2 = bx * c1 + by * s1
    b_r = by * c1 - bx * s1
    b_f = b_r * c23 + bz * s23
    b_n = bz * c23 - b_r * s23
    s6 = b_f * (a_n * s4 - a_e2 * c4) + a_f * (b_e2 * c4 - b_n * s4)
    q6 = np.arctan2(s6, b_n * c4 + b_e2 * s4)
    q = np.stack([q1, q2, q3, q4, q5, q6], axis=1)
    valid = reachable & ~shoulder & ~wrist & (d2 > 0.0)
    q[~valid] = 0.0
    return BatchIK(q=q, reachable=reachable, shoulder_singular=shoulder, wrist_singular=wrist)
