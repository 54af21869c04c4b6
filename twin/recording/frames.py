"""The cell's frames for a recording's ``/tf``: the arm's links from its joints (the
twin's own chain, :func:`twin.sim.urdf.arm_joints`, through :mod:`.model`), the axis,
the path, the part and the camera, each as (parent, child, translation [m], quaternion
x y z w).

The world frame is the twin's: the robot's base frame with q7 = 0 (on a rail the base
rides along the axis from there; on a conveyor the belt and the part do). Every link
frame is parallel to the base frame at q = 0 (SPEC section 2), so a link's transform
from its parent is its joint's origin and a rotation about its joint's axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["CellFrames", "CellModel", "Frame", "Slot", "quat_from_matrix"]

Frame = tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]
"""(parent, child, translation of the child in the parent [m], its rotation as a unit
quaternion x, y, z, w)."""


@dataclass(frozen=True)
class CellModel:
    """The cell in numbers [m, rad], for the recording process (made by
    :func:`twin.recording.model.cell_model` from the scene).

    Attributes:
        joints: The arm's chain from ``base`` to ``tcp``: (parent, child, the child's
            origin in the parent, its joint's axis; none: fixed) each.
        rail: The base rides the axis (else the belt and the part do).
        direction: The axis's unit vector c; ``p_path``, ``R_path``: the path frame in
            the base frame at q7 = 0.
        parts: The scene's parts: (frame name, position, yaw) each.
        camera: (R_cell_cam, p_cell_cam, K, distortion, (width, height)) or None; the
            matrices as rows.
        meshes: (frame, entity id, (vertices: x y z each, as float32; triangles: three
            vertex indices each), rgba) each.
        columns: The CSV's columns, in the order of a period's row.
        hidden_z_m: Where the parts not in the cell are kept, as the twin keeps them.
    """

    joints: tuple[tuple[str, str, tuple[float, ...], tuple[float, ...]], ...]
    rail: bool
    direction: tuple[float, float, float]
    p_path: tuple[float, float, float]
    R_path: tuple[tuple[float, float, float], ...]
    parts: tuple[tuple[str, tuple[float, float, float], float], ...]
    camera: tuple | None
    meshes: tuple[tuple[str, str, tuple[Sequence[float], Sequence[int]], tuple[float, ...]], ...]
    columns: tuple[str, ...]
    hidden_z_m: float


@dataclass(frozen=True)
class Slot:
    """One moving frame of a tree, as a function of the period: its translation
    ``origin`` plus the axis's direction times the period's q7 (``along="q7"``) or the
    part's travel since it arrived (``"part"``), none (None); its rotation ``quat``, or
    with ``joint`` the turn about ``axis`` by that joint's angle."""

    parent: str
    child: str
    origin: tuple[float, float, float]
    along: str | None = None
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    joint: int | None = None
    axis: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def at(self, c, q: Sequence[float], q7_m: float, travel_m: float) -> Frame:
        """The frame at joint angles ``q`` [rad], ``q7_m`` and the part's ``travel_m``
        [m], ``c`` the axis's direction."""
        o = self.origin
        if self.along is None:
            p = o
        else:
            d = q7_m if self.along == "q7" else travel_m
            p = (o[0] + d * c[0], o[1] + d * c[1], o[2] + d * c[2])
        if self.joint is None:
            return (self.parent, self.child, p, self.quat)
        half = float(q[self.joint]) / 2
        s, a = math.sin(half), self.axis
        return (self.parent, self.child, p, (a[0] * s, a[1] * s, a[2] * s, math.cos(half)))


class CellFrames:
    """The cell's frames for one scene, split as a recording sends them: :meth:`slots`
    (and :meth:`moving`, their values) each recorded period (the arm's links; the rail's
    base, or the conveyor's belt, path and the part on it), :meth:`still` only when they
    change (the camera; the frames the axis does not move; the parts out of the cell,
    kept below the floor as the twin keeps them)."""

    def __init__(self, model) -> None:
        self.rail = model.rail
        self.c = model.direction
        self.p_path = model.p_path
        self.quat_path = quat_from_matrix(model.R_path)
        self.joints = model.joints
        self.hidden_z_m = model.hidden_z_m
        self.parts = [
            (name, at, (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
            for name, at, yaw in model.parts
        ]
        self.camera: Frame | None = None
        if model.camera is not None:  # its optical frame: x right, y down, z its view
            R, p = model.camera[0], model.camera[1]
            self.camera = ("world", "camera", p, quat_from_matrix(R))
        self._slots: dict[tuple[int, str], tuple[Slot, ...]] = {}

    def slots(self, part: int | None, prefix: str = "") -> tuple[Slot, ...]:
        """The moving frames while the scene's part ``part`` (its index; None: none) is
        in the cell; ``prefix``: a second arm's tree (the base and links only:
        ``robot/``, from the real robot's feedback)."""
        key = (-1 if part is None else part, prefix)
        if key not in self._slots:
            self._slots[key] = tuple(self._make_slots(part, prefix))
        return self._slots[key]

    def _make_slots(self, part: int | None, prefix: str) -> list[Slot]:
        zero = (0.0, 0.0, 0.0)
        out: list[Slot] = []
        if self.rail:
            out.append(Slot("world", prefix + "base", zero, along="q7"))
        elif prefix:  # (the twin's base is still, the second tree's goes with each period)
            out.append(Slot("world", prefix + "base", zero))
        for i, (parent, child, origin, axis) in enumerate(self.joints):
            turn = {"joint": i, "axis": tuple(axis)} if axis else {}
            out.append(Slot(prefix + parent, prefix + child, tuple(origin), **turn))
        if prefix or self.rail:
            return out
        out.append(Slot("world", "belt", zero, along="q7"))
        out.append(Slot("world", "path", tuple(self.p_path), along="q7", quat=self.quat_path))
        if part is not None and part < len(self.parts):
            name, at, quat = self.parts[part]
            out.append(Slot("world", name, tuple(at), along="part", quat=quat))
        return out

    def moving(
        self, q: Sequence[float], q7_m: float, part: tuple[int, float] | None, prefix: str = ""
    ) -> list[Frame]:
        """The frames that move, at q1..q6 [rad] and q7 [m], ``part`` (its index, q7
        when it arrived [m]) in the cell; ``prefix`` as :meth:`slots` says."""
        index, travel = (None, 0.0) if part is None else (part[0], q7_m - part[1])
        return [s.at(self.c, q, q7_m, travel) for s in self.slots(index, prefix)]

    def still(self, part: tuple[int, float] | None) -> list[Frame]:
        """The frames that do not move while ``part`` is the one in the cell."""
        out: list[Frame] = [] if self.camera is None else [self.camera]
        if self.rail:
            out.append(("world", "path", self.p_path, self.quat_path))
        else:
            out.append(("world", "base", (0.0, 0.0, 0.0), _ID))
        index = part[0] if part is not None else None
        for i, (name, at, quat) in enumerate(self.parts):
            if i != index:
                out.append(("world", name, (0.0, 0.0, self.hidden_z_m), _ID))
            elif self.rail:  # (on a rail the part lies still)
                out.append(("world", name, at, quat))
        return out


def quat_from_matrix(R: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """A rotation matrix (3 rows of 3) as a unit quaternion (x, y, z, w), w >= 0."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = ([float(v) for v in row] for row in R)
    t = r00 + r11 + r22
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = ((r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, s / 4)
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = (s / 4, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s)
    elif r11 >= r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = ((r01 + r10) / s, s / 4, (r12 + r21) / s, (r02 - r20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = ((r02 + r20) / s, (r12 + r21) / s, s / 4, (r10 - r01) / s)
    n = math.sqrt(sum(v * v for v in q))
    x, y, z, w = (v / n for v in q)
    return (-x, -y, -z, -w) if w < 0 else (x, y, z, w)


_ID = (0.0, 0.0, 0.0, 1.0)
