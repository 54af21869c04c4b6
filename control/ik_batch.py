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

    # Contiguous columns: the arithmetic below runs about a third faster on them.
    ax, ay, az = np.ascontiguousarray(a.T)
    bx, by, bz = np.ascontiguousarray(b.T)
    Rx, Ry, Rz = np.ascontiguousarray((r - geom.L4 * a).T)
    rho = np.hypot(Rx, Ry)
    shoulder = rho < SHOULDER_EPS_M
    rho_safe = np.where(shoulder, 1.0, rho)
    q1 = -np.arctan2(Rx, Ry)
    s1, c1 = -Rx / rho_safe, Ry / rho_safe
    if k1:
        turn = np.where(q1 <= 0.0, 1.0, -1.0)
        q1 = q1 + np.pi * turn
        s1, c1 = -s1, -c1
    h = Rz - geom.L1
    L2, L3e = geom.L2, geom.L3e
    c3 = (rho * rho + h * h - L2 * L2 - L3e * L3e) / (2.0 * L2 * L3e)
    reachable = np.abs(c3) <= 1.0 + 1e-12
    c3 = np.clip(c3, -1.0, 1.0)
    s3 = k2 * np.sqrt(1.0 - c3 * c3)
    alpha = np.arctan2(h, rho)
    if k1:
        alpha = np.pi - alpha
    q2 = alpha - np.arctan2(L3e * s3, L2 + L3e * c3)
    q2 = (q2 + np.pi) % (2.0 * np.pi) - np.pi
    q3 = np.arctan2(s3, c3) - geom.theta
    q3 = np.where(q3 < -np.pi, q3 + 2.0 * np.pi, q3)
    q23 = q2 + q3
    s23, c23 = np.sin(q23), np.cos(q23)
    a_f = -ax * s1 * c23 + ay * c1 * c23 + az * s23
    a_e2 = ax * c1 + ay * s1
    a_n = ax * s1 * s23 - ay * c1 * s23 + az * c23
    s5_abs = np.hypot(a_e2, a_n)
    wrist = s5_abs < WRIST_EPS
    q5 = k3 * np.arctan2(s5_abs, a_f)
    s5_safe = np.where(wrist, 1.0, s5_abs)
    s4, c4 = k3 * a_n / s5_safe, -k3 * a_e2 / s5_safe
    q4 = np.arctan2(s4, c4)
    ex = c4 * s1 * s23 + s4 * c1
    ey = -c4 * c1 * s23 + s4 * s1
    ez = c4 * c23
    k6 = (ey * bz - ez * by) * ax + (ez * bx - ex * bz) * ay + (ex * by - ey * bx) * az
    q6 = np.arctan2(k6, bx * ex + by * ey + bz * ez)
    q = np.stack([q1, q2, q3, q4, q5, q6], axis=1)
    valid = reachable & ~shoulder & ~wrist
    q[~valid] = 0.0
    return BatchIK(q=q, reachable=reachable, shoulder_singular=shoulder, wrist_singular=wrist)
