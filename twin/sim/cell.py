"""The PyBullet cell: the arm (URDF from its description, so its kinematics equal
:func:`control.kinematics.fk`), the redundant axis as a prismatic joint (a rail under
the base, or a conveyor carrying the part), link meshes made with trimesh, and the
seven DC-motor drives of :mod:`twin.sim.drives` in torque control.

The rotor inertias J_E n^2 dwarf the links' (10 kg m^2 against about 1 on joint 1 of
the paper's arm) and PyBullet has no armature term, so each period the joint-space
model of the links (mass matrix M and bias h from PyBullet) is solved with them:
``(M + J_r) qdd = tau_motor - friction - h``, and the torque handed to PyBullet is
``tau_motor - friction - J_r qdd``, which makes PyBullet's own step produce that qdd.

Every call passes ``physicsClientId``: several cells can live in one process.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from twin.files.drives import DriveSettings, MismatchDraw
from twin.files.robot import RobotDescription
from twin.files.scene import Scene
from twin.files.tables import CellSettings, PlacedPart
from twin.sim import drive_core
from twin.sim.bullet import pb
from twin.sim.cell_camera import _CellCamera
from twin.sim.drives import Drives
from twin.sim.dynamics import chain_array, readings_belt, readings_rail
from twin.sim.meshes import belt_mesh, link_meshes, part_mesh, write_meshes
from twin.sim.optics import CameraOptics
from twin.sim.urdf import LinkInertia, arm_urdf, conveyor_urdf, link_inertias

__all__ = ["HIDDEN_Z_M", "Cell", "wrap_pi"]

_PERM_BACK = np.array([6, 0, 1, 2, 3, 4, 5])  # q1..q7 to PyBullet's order
_ALL6, _ALL7 = list(range(6)), list(range(7))
_TORQUE = pb.TORQUE_CONTROL
_SIZE_BELT, _SIZE_RAIL = drive_core.READINGS_SIZE
HIDDEN_Z_M = -20.0
"""Where the parts not in the cell wait, out of every view [m] (z of the cell frame)."""
_TWO_PI = 2.0 * math.pi


class Cell(_CellCamera):
    """One PyBullet world with the arm, its axis and drives.

    Args:
        scene: The scene (robot, axis).
        settings: Drives, axis mass, physics period.
        gui: Open PyBullet's window (needs a display) instead of DIRECT.
    """

    def __init__(self, scene: Scene, settings: CellSettings, gui: bool = False) -> None:
        robot: RobotDescription = scene.robot
        if robot.links is None:
            raise TwincellError(f"{robot.path}: the twin needs a [links] table (masses)")
        self.scene = scene
        self.settings = settings
        self.geom = robot.geometry
        # The bodies and drives as they are, and as the controllers are told (a mismatch
        # draw moves the first away from the second; without one they are the same).
        self.mismatch = settings.mismatch.draw() if settings.mismatch is not None else None
        told = settings.drives
        self.drives = Drives(told, settings.physics_dt_s, _plant_drives(told, self.mismatch))
        self._rail = scene.axis.kind == "rail"
        self.layout = drive_core.LAYOUT_RAIL if self._rail else drive_core.LAYOUT_BELT
        """How :meth:`readings` lays out the world's numbers (twin.sim.drive_core)."""
        self._c = np.asarray(scene.axis.direction, dtype=float)
        self._c_floats = tuple(float(v) for v in self._c)
        self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.cid < 0:
            raise TwincellError("PyBullet could not open a window (no display?); drop --gui")
        self._tmp = tempfile.TemporaryDirectory(prefix="twincell-")
        folder = Path(self._tmp.name)
        meshes = write_meshes(link_meshes(self.geom), folder)
        told_inertias = link_inertias(self.geom, robot.links)
        axis_mass = max(settings.axis_mass_kg, 1e-3)
        cid = self.cid
        if self._rail:
            told_inertias["base"] = LinkInertia(axis_mass, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
        rail_axis = tuple(self._c) if self._rail else None

        def load_arm(inertias: dict[str, LinkInertia], client: int, name: str) -> int:
            urdf = arm_urdf(self.geom, robot.name, inertias, meshes, rail_axis=rail_axis)
            path = folder / name
            path.write_text(urdf, encoding="utf-8")
            flags = pb.URDF_USE_INERTIA_FROM_FILE
            return pb.loadURDF(str(path), useFixedBase=True, flags=flags, physicsClientId=client)

        plant_inertias = _plant_inertias(told_inertias, self.mismatch)
        self.arm = load_arm(plant_inertias, cid, "arm.urdf")
        # The links' model (mass matrix, bias) of the bodies as they are, for the rotors'
        # solve, and as the computed-torque controller is told they are (the same chain
        # PyBullet was given: twin.sim.dynamics)
        self._chain = chain_array(self.geom, plant_inertias, rail_axis)
        self._told_chain = self._chain
        if self.drives.needs_model and self.mismatch is not None:
            self._told_chain = chain_array(self.geom, told_inertias, rail_axis)
        n_arm = pb.getNumJoints(self.arm, physicsClientId=cid)
        self._arm_joints = list(range(1, 7)) if self._rail else list(range(0, 6))
        self._tcp_link = n_arm - 1
        self.conveyor = None
        if not self._rail:
            self.conveyor = self._make_conveyor(folder, axis_mass)
        self._parts, self._outlines = self._make_parts(folder, scene)
        self.present_part: int | None = 0 if scene.parts else None
        self._pictures = 0  # the camera's pictures rendered (each its own noise)
        self._optics: tuple[tuple, CameraOptics] | None = None  # (its view, the optics)
        self._q7_arrive = scene.q7_start_m
        self._set_physics(settings.physics_dt_s)

    def _make_parts(self, folder: Path, scene: Scene) -> tuple[list, list]:
        """The scene's parts: bodies without mass or collision (the belt's mass includes
        them), put where they are each time the camera looks; one in the cell at a time.
        (body, position [m], yaw [rad]) of each part: the scene's, then those added while
        running (a real camera's parts, made from what it saw); and each part's outline
        and thickness, for the camera's edge pixels (None: a part made while running,
        known by its mesh alone)."""
        bodies = [
            (
                self._make_part_body(folder / f"part{i}.obj", placed),
                np.asarray(placed.position_m, dtype=float),
                placed.yaw_rad,
            )
            for i, placed in enumerate(scene.parts)
        ]
        outlines: list[tuple[object, float] | None] = [
            (placed.part.polygon, placed.part.thickness_m) for placed in scene.parts
        ]
        return bodies, outlines

    def _set_physics(self, physics_dt_s: float) -> None:
        """The bodies undamped and their joints' motors off (the drives' torques move
        them), gravity and the physics period set; the belt's own mass and bias kept."""
        cid = self.cid
        bodies = [self.arm] + ([self.conveyor] if self.conveyor is not None else [])
        for body in bodies:
            for link in range(-1, pb.getNumJoints(body, physicsClientId=cid)):
                pb.changeDynamics(
                    body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid
                )
            joints = list(range(pb.getNumJoints(body, physicsClientId=cid)))
            pb.setJointMotorControlArray(
                body, joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(joints), physicsClientId=cid
            )
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        pb.setTimeStep(physics_dt_s, physicsClientId=cid)
        if self.conveyor is not None:
            c = self.conveyor
            self._belt_model = (
                pb.calculateMassMatrix(c, [0.0], physicsClientId=cid)[0][0],
                pb.calculateInverseDynamics(c, [0.0], [0.0], [0.0], physicsClientId=cid)[0],
            )

    def _make_part_body(self, mesh_file: Path, placed: PlacedPart) -> int:
        cid = self.cid
        part_mesh(placed.part).export(mesh_file)
        vis = pb.createVisualShape(
            pb.GEOM_MESH,
            fileName=str(mesh_file),
            rgbaColor=list(placed.part.colour),
            physicsClientId=cid,
        )
        return pb.createMultiBody(
            baseMass=0.0,
            baseVisualShapeIndex=vis,
            basePosition=[0.0, 0.0, HIDDEN_Z_M],
            physicsClientId=cid,
        )

    def add_part(self, mesh_file: Path, rgba: tuple[float, float, float, float]) -> int:
        """A part made while running (its mesh in the cell frame, as it lay with the axis
        where :meth:`show_part` is told); returns its index for :meth:`show_part`."""
        cid = self.cid
        vis = pb.createVisualShape(
            pb.GEOM_MESH, fileName=str(mesh_file), rgbaColor=list(rgba), physicsClientId=cid
        )
        body = pb.createMultiBody(
            baseMass=0.0,
            baseVisualShapeIndex=vis,
            basePosition=[0.0, 0.0, HIDDEN_Z_M],
            physicsClientId=cid,
        )
        self._parts.append((body, np.zeros(3), 0.0))
        self._outlines.append(None)
        return len(self._parts) - 1

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        """Part ``index`` arrives (None: no part in the cell). It is put at its
        ``position_m`` with the axis at ``q7_m`` (default: where q7 starts); on a conveyor
        it rides the belt from there."""
        self.present_part = index
        self._q7_arrive = self.scene.q7_start_m if q7_m is None else q7_m

    def _part_at(self, i: int, q7: float) -> np.ndarray:
        """Where part ``i`` is with the axis at q7 [m] (on the belt it rides along)."""
        pos = self._parts[i][1]
        return pos if self._rail else pos + (q7 - self._q7_arrive) * self._c

    def place_parts(self, q7: float) -> None:
        """The present part where it is with the axis at q7 (on the belt it rides along),
        the others out of sight."""
        cid = self.cid
        for i, (body, _, yaw) in enumerate(self._parts):
            pos = self._part_at(i, q7)
            if i != self.present_part:
                pos = np.array([0.0, 0.0, HIDDEN_Z_M])
            quat = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
            pb.resetBasePositionAndOrientation(body, pos.tolist(), quat, physicsClientId=cid)

    def _make_conveyor(self, folder: Path, mass: float) -> int:
        """The belt (a prismatic joint along the axis). The conveyor's frame sits at the
        first part's place, the belt's top at its bottom."""
        mesh = write_meshes({"belt": belt_mesh()}, folder)["belt"]
        path = folder / "conveyor.urdf"
        path.write_text(conveyor_urdf(tuple(self._c), mass, mesh), encoding="utf-8")
        flags = pb.URDF_USE_INERTIA_FROM_FILE
        pos = list(self.scene.parts[0].position_m) if self.scene.parts else [0.0, 0.6, 0.0]
        return pb.loadURDF(
            str(path), basePosition=pos, useFixedBase=True, flags=flags, physicsClientId=self.cid
        )

    # --- state -------------------------------------------------------------------------

    def reset(self, q: tuple[float, ...], q7: float) -> None:
        """Put the joints at q1..q6, q7 at rest and the drives at zero current."""
        cid = self.cid
        for j, v in zip(self._arm_joints, q, strict=True):
            pb.resetJointState(self.arm, j, v, 0.0, physicsClientId=cid)
        body, joint = (self.arm, 0) if self._rail else (self.conveyor, 0)
        pb.resetJointState(body, joint, q7, 0.0, physicsClientId=cid)
        self.drives.reset()

    def state(self) -> tuple[list[float], list[float]]:
        """Measured q1..q7 and their speeds (the twin's sensors)."""
        q, qd = self.sense()
        if self._rail:
            return [*q[1:], q[0]], [*qd[1:], qd[0]]
        return list(q), list(qd)

    def sense(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The joints' positions and speeds in the world's order (:attr:`layout`)."""
        cid = self.cid
        if self._rail:
            q, qd, _, _ = zip(*pb.getJointStates(self.arm, _ALL7, physicsClientId=cid), strict=True)
            return q, qd
        q, qd, _, _ = zip(*pb.getJointStates(self.arm, _ALL6, physicsClientId=cid), strict=True)
        belt = pb.getJointState(self.conveyor, 0, physicsClientId=cid)
        return (*q, belt[0]), (*qd, belt[1])

    def readings(
        self,
        q: tuple[float, ...],
        qd: tuple[float, ...],
        told: bool = False,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """At the world-order state (q, qd) (:meth:`sense`'s tuples), the state and the
        links' model (mass matrix, bias: what PyBullet's calculateMassMatrix and
        calculateInverseDynamics give, :mod:`twin.sim.dynamics`) in one array, in the
        world's :attr:`layout` (:data:`twin.sim.drive_core.LAYOUT_RAIL`, ``LAYOUT_BELT``);
        ``told``: of the bodies as the controllers are told they are (the same without a
        mismatch). ``out``: an array of :data:`twin.sim.drive_core.READINGS_SIZE` to
        write them in (a new one without)."""
        chain = self._told_chain if told else self._chain
        if self._rail:
            if out is None:
                out = np.empty(_SIZE_RAIL)
            readings_rail(chain, q, qd, out)
            return out
        # the belt: one body on a straight joint (the same as told): a constant mass,
        # and a bias that is its weight along the axis only
        mass, bias = self._belt_model
        if out is None:
            out = np.empty(_SIZE_BELT)
        readings_belt(chain, q, qd, bias, mass, out)
        return out

    @property
    def told_differs(self) -> bool:
        """The controllers are told of other bodies than these (a mismatch draw)."""
        return self._told_chain is not self._chain

    def model(self, q: list[float], qd: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """Joint-space mass matrix of the links (7 x 7, q1..q7 order) and the bias h, of
        the bodies as they are."""
        return self._model(q, qd, False)

    def told_model(self, q: list[float], qd: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """The same of the bodies as the controllers are told they are."""
        return self._model(q, qd, True)

    def _model(self, q: list[float], qd: list[float], told: bool):
        q, qd = tuple(map(float, q)), tuple(map(float, qd))
        qw, qdw = ((q[6], *q[:6]), (qd[6], *qd[:6])) if self._rail else (q, qd)
        M, h = np.empty((7, 7)), np.empty(7)
        drive_core.unpack(self.readings(qw, qdw, told), self.layout, np.empty(7), np.empty(7), h, M)
        return M, h

    def tcp_base(self, q7: float) -> tuple[float, float, float]:
        """The actual TCP in the arm's base frame [m], from PyBullet's link state (at
        q7 [m]; a run takes the forward kinematics of the measured joints instead,
        :meth:`twin.plants.TwinPlant.tcp_base`: the same point to PyBullet's rounding,
        at a fifth of the cost)."""
        x, y, z = pb.getLinkState(
            self.arm, self._tcp_link, computeForwardKinematics=True, physicsClientId=self.cid
        )[4]
        if self._rail:
            c0, c1, c2 = self._c_floats
            return (x - q7 * c0, y - q7 * c1, z - q7 * c2)
        return (x, y, z)

    # --- one period --------------------------------------------------------------------

    def step(self, q: list[float], qd: list[float], M: np.ndarray, h: list[float]) -> None:
        """Advance the currents under the drives' voltages, then the mechanics, one period.

        ``M``, ``h``: the plant's model at (q, qd) (:meth:`model`). PyBullet knows the
        links but not the rotors: the acceleration is solved from (M + J_r) qdd =
        tau_m - friction - h, and the links are given tau_m - friction - J_r qdd.
        """
        self.apply(self.drives.link_torques(qd, M, h))

    def apply(self, tau: np.ndarray) -> None:
        """Give the links ``tau`` (q1..q7 order) and step the physics one period."""
        tau = np.asarray(tau, dtype=float)
        self.apply_world((tau[_PERM_BACK] if self._rail else tau).tolist())

    def apply_world(self, tau: Sequence[float]) -> None:
        """Give the links ``tau`` (the world's joint order, :meth:`sense`'s) and step the
        physics one period."""
        cid = self.cid
        if self._rail:
            pb.setJointMotorControlArray(self.arm, _ALL7, _TORQUE, forces=tau, physicsClientId=cid)
        else:
            pb.setJointMotorControlArray(
                self.arm, _ALL6, _TORQUE, forces=tau[:6], physicsClientId=cid
            )
            pb.setJointMotorControl2(self.conveyor, 0, _TORQUE, force=tau[6], physicsClientId=cid)
        pb.stepSimulation(physicsClientId=cid)

    def close(self) -> None:
        if pb.isConnected(self.cid):
            pb.disconnect(self.cid)
        self._tmp.cleanup()

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wrap_pi(x: float) -> float:
    """x into [-pi, pi] (the nearest multiple of 2 pi taken off)."""
    return math.remainder(x, _TWO_PI)


def _plant_drives(told: DriveSettings, draw: MismatchDraw | None) -> DriveSettings | None:
    """The drives as they are: the draw's resistances and frictions (None: as told)."""
    if draw is None:
        return None
    return replace(
        told,
        R_ohm=tuple(r * f for r, f in zip(told.R_ohm, draw.resistance, strict=True)),
        viscous=tuple(b * f for b, f in zip(told.viscous, draw.friction, strict=True)),
        coulomb=tuple(c * f for c, f in zip(told.coulomb, draw.friction, strict=True)),
    )


def _plant_inertias(
    told: dict[str, LinkInertia], draw: MismatchDraw | None
) -> dict[str, LinkInertia]:
    """The links as they are: masses and inertias by the draw's factors, the payload at
    the tool the draw's (None: as told)."""
    if draw is None:
        return told
    out = dict(told)
    for k in range(6):
        name = f"link{k + 1}"
        li = told[name]
        fm, fj = draw.link_mass[k], draw.link_inertia[k]
        out[name] = LinkInertia(li.mass_kg * fm, li.com_m, tuple(x * fj for x in li.inertia_kg_m2))
    tcp = told["tcp"]
    out["tcp"] = LinkInertia(max(draw.payload_kg, 1e-3), tcp.com_m, tcp.inertia_kg_m2)
    return out
