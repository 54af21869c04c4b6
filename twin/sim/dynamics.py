"""The links' joint-space model, compiled (numba): the mass matrix M(q) and the bias
h(q, qd) (gravity, Coriolis and centrifugal torques) of the arm's chain, the rail's
carriage first when it has one; the numbers the drives' rotor solve needs each physics
step (:func:`twin.sim.drive_core.link_torques`), and the computed-torque controller's.

They are what PyBullet's ``calculateMassMatrix`` and ``calculateInverseDynamics`` give of
the same bodies (a test holds them to it): the chain is the one :func:`arm_urdf` writes,
its frames parallel at q = 0, each link's inertia diagonal in its own frame about its
centre of mass. Worked in the world frame: the Newton-Euler recursion for h, the
composite rigid bodies for M (spatial vectors about the world's origin).

A chain is one float array ``D`` (n, :data:`N_COL`), a row a moving link from the base
out (:func:`chain_array`): the joint's kind (0 revolute, 1 prismatic), its origin in the
parent's frame [m], its axis, the link's mass [kg], centre of mass [m] and principal
inertias [kg m^2]; a fixed link (the tool) is merged into the link it is fixed to.
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64 as f8
from numba import njit, types, void

from control.kinematics import ArmGeometry
from twin.sim.urdf import ARM_LINKS, LinkInertia, arm_joints

__all__ = ["GRAVITY_M_S2", "N_COL", "chain_array", "chain_model", "readings_belt", "readings_rail"]

GRAVITY_M_S2 = 9.81  # along -z of the world, as the cell's PyBullet worlds have it
REVOLUTE, PRISMATIC = 0.0, 1.0
D_KIND, D_ORIGIN, D_AXIS, D_MASS, D_COM, D_INERTIA = 0, 1, 4, 7, 8, 11
N_COL = 14

RM = types.Array(f8, 2, "A", readonly=True)
_T7 = types.UniTuple(f8, 7)


def _merged(a: LinkInertia, b: LinkInertia, at_m: tuple[float, ...]) -> LinkInertia:
    """Link ``a`` with ``b`` fixed to it, b's frame at ``at_m`` in a's and parallel."""
    m = a.mass_kg + b.mass_kg
    ca, cb = np.asarray(a.com_m), np.asarray(at_m) + np.asarray(b.com_m)
    c = (a.mass_kg * ca + b.mass_kg * cb) / m
    inertia = np.diag(a.inertia_kg_m2) + np.diag(b.inertia_kg_m2)
    for mass, d in ((a.mass_kg, ca - c), (b.mass_kg, cb - c)):  # parallel axes
        inertia += mass * (d @ d * np.eye(3) - np.outer(d, d))
    off = inertia - np.diag(np.diag(inertia))
    if np.abs(off).max() > 1e-12 * np.abs(inertia).max():
        raise ValueError(f"merged link inertia is not diagonal in the link's frame: {inertia}")
    return LinkInertia(m, tuple(c.tolist()), tuple(np.diag(inertia).tolist()))


def chain_array(
    geom: ArmGeometry,
    inertias: dict[str, LinkInertia],
    rail_axis: tuple[float, float, float] | None = None,
) -> np.ndarray:
    """``D`` of the arm :func:`arm_urdf` writes with these ``inertias`` (on the rail
    along ``rail_axis``, its carriage the ``base`` link, when given)."""
    joints = arm_joints(geom)
    fixed_name, fixed_at, _ = joints[-1]
    assert fixed_name == "tcp_fixed"
    links = dict(inertias)
    links["link6"] = _merged(links["link6"], links["tcp"], fixed_at)
    rows = []
    if rail_axis is not None:
        base = links["base"]
        rows.append([PRISMATIC, 0.0, 0.0, 0.0, *rail_axis, base.mass_kg, *base.com_m])
        rows[-1] += list(base.inertia_kg_m2)
    for (_, origin, axis), link in zip(joints[:-1], ARM_LINKS[1:-1], strict=True):
        li = links[link]
        rows.append([REVOLUTE, *origin, *axis, li.mass_kg, *li.com_m, *li.inertia_kg_m2])
    return np.array(rows, dtype=float)


_V3 = types.UniTuple(f8, 3)


@njit(_V3(_V3, _V3), cache=True, inline="always")
def _cross(a, b):  # pragma: no cover (compiled)
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(_V3(f8[:, :], f8, f8, f8), cache=True, inline="always")
def _rot(R, x, y, z):  # pragma: no cover (compiled)
    """R (x, y, z)."""
    return (
        R[0, 0] * x + R[0, 1] * y + R[0, 2] * z,
        R[1, 0] * x + R[1, 1] * y + R[1, 2] * z,
        R[2, 0] * x + R[2, 1] * y + R[2, 2] * z,
    )


@njit(void(f8[:, :], f8[:, :], f8, f8, f8, f8), cache=True)
def _turn(R, tmp, x, y, z, angle):  # pragma: no cover (compiled)
    """R <- R Rot(axis (x, y, z), angle) (Rodrigues; ``tmp`` a 3 x 3 scratch)."""
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    r00, r01, r02 = c + x * x * t, x * y * t - z * s, x * z * t + y * s
    r10, r11, r12 = y * x * t + z * s, c + y * y * t, y * z * t - x * s
    r20, r21, r22 = z * x * t - y * s, z * y * t + x * s, c + z * z * t
    for j in range(3):
        a0, a1, a2 = R[j, 0], R[j, 1], R[j, 2]
        tmp[j, 0] = a0 * r00 + a1 * r10 + a2 * r20
        tmp[j, 1] = a0 * r01 + a1 * r11 + a2 * r21
        tmp[j, 2] = a0 * r02 + a1 * r12 + a2 * r22
    R[:, :] = tmp


@njit(void(RM, f8[:], f8[:], f8[:, :], f8[:]), cache=True)
def chain_model(D, q, qd, M, h) -> None:  # pragma: no cover (compiled)
    """M(q) (n, n) and h(q, qd) (n,) of the chain ``D`` at joint positions ``q`` and
    speeds ``qd`` (n,), in the chain's order."""
    n = D.shape[0]
    R = np.eye(3)  # the link's orientation, world
    Rn = np.empty((3, 3))
    o = (0.0, 0.0, 0.0)  # its origin
    w = (0.0, 0.0, 0.0)  # its angular velocity
    dw = (0.0, 0.0, 0.0)  # its angular acceleration
    acc = (0.0, 0.0, GRAVITY_M_S2)  # its origin's acceleration: the base's, gravity up
    Z = np.empty((n, 3))  # each joint's axis, world
    Org = np.empty((n, 3))  # each link's origin (on its joint), world
    C = np.empty((n, 3))  # each centre of mass from its link's origin, world
    F = np.empty((n, 3))  # each link's force, and moment about its centre of mass
    N = np.empty((n, 3))
    Iw = np.empty((n, 3, 3))  # each link's inertia about its centre of mass, world
    for i in range(n):
        r = _rot(R, D[i, D_ORIGIN], D[i, D_ORIGIN + 1], D[i, D_ORIGIN + 2])
        z = _rot(R, D[i, D_AXIS], D[i, D_AXIS + 1], D[i, D_AXIS + 2])
        v = (z[0] * qd[i], z[1] * qd[i], z[2] * qd[i])
        prismatic = D[i, D_KIND] == PRISMATIC
        if prismatic:
            r = (r[0] + z[0] * q[i], r[1] + z[1] * q[i], r[2] + z[2] * q[i])
        t1, t2 = _cross(dw, r), _cross(w, _cross(w, r))
        acc = (acc[0] + t1[0] + t2[0], acc[1] + t1[1] + t2[1], acc[2] + t1[2] + t2[2])
        t3 = _cross(w, v)
        if prismatic:  # the Coriolis term of a slide on a turning link
            acc = (acc[0] + 2.0 * t3[0], acc[1] + 2.0 * t3[1], acc[2] + 2.0 * t3[2])
        else:
            _turn(R, Rn, D[i, D_AXIS], D[i, D_AXIS + 1], D[i, D_AXIS + 2], q[i])
            dw = (dw[0] + t3[0], dw[1] + t3[1], dw[2] + t3[2])
            w = (w[0] + v[0], w[1] + v[1], w[2] + v[2])
        o = (o[0] + r[0], o[1] + r[1], o[2] + r[2])
        rc = _rot(R, D[i, D_COM], D[i, D_COM + 1], D[i, D_COM + 2])
        t1, t2 = _cross(dw, rc), _cross(w, _cross(w, rc))
        mass = D[i, D_MASS]
        for k in range(3):
            Z[i, k], Org[i, k], C[i, k] = z[k], o[k], rc[k]
            F[i, k] = mass * (acc[k] + t1[k] + t2[k])
        I = Iw[i]  # noqa: E741  (R diag(I) R^T)
        for j in range(3):
            for k in range(3):
                s = 0.0
                for m in range(3):
                    s += R[j, m] * D[i, D_INERTIA + m] * R[k, m]
                I[j, k] = s
        Idw = _rot(I, dw[0], dw[1], dw[2])
        t1 = _cross(w, _rot(I, w[0], w[1], w[2]))
        for k in range(3):
            N[i, k] = Idw[k] + t1[k]
    f = (0.0, 0.0, 0.0)
    mo = (0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):  # the force and moment each joint carries, tool inwards
        if i < n - 1:
            d = (Org[i + 1, 0] - Org[i, 0], Org[i + 1, 1] - Org[i, 1], Org[i + 1, 2] - Org[i, 2])
            t1 = _cross(d, f)
            mo = (mo[0] + t1[0], mo[1] + t1[1], mo[2] + t1[2])
        Fi = (F[i, 0], F[i, 1], F[i, 2])
        t1 = _cross((C[i, 0], C[i, 1], C[i, 2]), Fi)
        mo = (mo[0] + N[i, 0] + t1[0], mo[1] + N[i, 1] + t1[1], mo[2] + N[i, 2] + t1[2])
        f = (f[0] + Fi[0], f[1] + Fi[1], f[2] + Fi[2])
        g = f if D[i, D_KIND] == PRISMATIC else mo
        h[i] = Z[i, 0] * g[0] + Z[i, 1] * g[1] + Z[i, 2] * g[2]
    # M: the composite inertia of links i..n-1 (spatial, about the world's origin) on
    # joint i's motion, against each inner joint's motion
    S = np.empty((n, 6))
    for i in range(n):
        z = (Z[i, 0], Z[i, 1], Z[i, 2])
        if D[i, D_KIND] == PRISMATIC:
            S[i, 0] = S[i, 1] = S[i, 2] = 0.0
            S[i, 3], S[i, 4], S[i, 5] = z
        else:
            S[i, 0], S[i, 1], S[i, 2] = z
            S[i, 3], S[i, 4], S[i, 5] = _cross((Org[i, 0], Org[i, 1], Org[i, 2]), z)
    Ic = np.zeros((6, 6))
    force = np.empty(6)
    for i in range(n - 1, -1, -1):
        c = (Org[i, 0] + C[i, 0], Org[i, 1] + C[i, 1], Org[i, 2] + C[i, 2])
        mass = D[i, D_MASS]
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        for j in range(3):
            for k in range(3):
                Ic[j, k] += Iw[i, j, k] + mass * ((cc if j == k else 0.0) - c[j] * c[k])
        # m [c]x (upper right) and its transpose (lower left), m 1 (lower right)
        for j, k, v in ((0, 1, -c[2]), (0, 2, c[1]), (1, 2, -c[0])):
            Ic[j, 3 + k] += mass * v
            Ic[k, 3 + j] -= mass * v
            Ic[3 + k, j] += mass * v
            Ic[3 + j, k] -= mass * v
        for k in range(3):
            Ic[3 + k, 3 + k] += mass
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += Ic[j, k] * S[i, k]
            force[j] = s
        for j in range(i + 1):
            s = 0.0
            for k in range(6):
                s += S[j, k] * force[k]
            M[i, j] = s
            M[j, i] = s


@njit(void(RM, _T7, _T7, f8[:]), cache=True)
def readings_rail(D, q, qd, out) -> None:  # pragma: no cover (compiled)
    """The world's readings of :data:`twin.sim.drive_core.LAYOUT_RAIL` into ``out``:
    q, qd (PyBullet's order, the rail first), h, M of the chain ``D`` (7 links)."""
    qa, qda = np.empty(7), np.empty(7)
    for j in range(7):
        qa[j], qda[j] = q[j], qd[j]
        out[j], out[7 + j] = q[j], qd[j]
    M = np.empty((7, 7))
    chain_model(D, qa, qda, M, out[14:21])
    for j in range(7):
        for k in range(7):
            out[21 + 7 * j + k] = M[j, k]


@njit(void(RM, _T7, _T7, f8, f8, f8[:]), cache=True)
def readings_belt(D, q, qd, bias, mass, out) -> None:  # pragma: no cover (compiled)
    """The world's readings of :data:`twin.sim.drive_core.LAYOUT_BELT` into ``out``:
    q, qd (the arm's six, the belt last), the arm's h (the chain ``D``, 6 links), the
    belt's ``bias``, the arm's M, the belt's ``mass``."""
    qa, qda = np.empty(6), np.empty(6)
    for j in range(7):
        out[j], out[7 + j] = q[j], qd[j]
    for j in range(6):
        qa[j], qda[j] = q[j], qd[j]
    M = np.empty((6, 6))
    chain_model(D, qa, qda, M, out[14:20])
    out[20] = bias
    for j in range(6):
        for k in range(6):
            out[21 + 6 * j + k] = M[j, k]
    out[57] = mass
