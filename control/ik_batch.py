"""Analytic IK of one configuration for many poses, for choosing configurations and
scanning paths: the compiled solve that :func:`control.kinematics.ik` runs
(:func:`control.ik_core.solve`, SPEC section 3), in a compiled loop. Singular and
unreachable poses do not raise: they are flagged, and their rows hold zeros, never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from control import ik_core
from control.errors import InputError
from control.kinematics import UNIT_TOL, ArmGeometry, check_config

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


def _shaped(name: str, v: object) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(name, f"expected an array of shape (N, 3), got shape {arr.shape}")
    return arr


def _check_batch(name: str, v: object) -> np.ndarray:
    arr = _shaped(name, v)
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
    r, a, b = _shaped("r", r), _shaped("a", a), _shaped("b", b)
    if not (r.shape == a.shape == b.shape):
        raise InputError("r, a, b", f"shapes differ: {r.shape}, {a.shape}, {b.shape}")

    n = len(r)
    q = np.empty((n, 6))
    flags = np.empty(n, dtype=np.int64)
    ik_core.solve_many(geom.ik_array, r, a, b, k1, k2, k3, q, flags)
    bad = flags & ik_core.BAD_FRAME
    if bad.any():  # the kernel checks each frame; this says what is wrong
        _check_poses(r, a, b)
        i = int(np.flatnonzero(bad)[0])
        raise InputError("r, a, b", f"row {i} is not a finite orthonormal frame")
    return BatchIK(
        q=q,
        reachable=(flags & ik_core.UNREACHABLE) == 0,
        shoulder_singular=(flags & ik_core.SHOULDER) != 0,
        wrist_singular=(flags & ik_core.WRIST) != 0,
    )
