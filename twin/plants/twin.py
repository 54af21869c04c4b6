"""The twin as the plant of a run: the cell's sensors give the measured q7 and the
actual arm; the drives' controllers follow the control cycle's references, shaped as a
robot's are (:func:`twin.plants.base.reference_shaper`: the joint limits, speeds and
acceleration), so the twin alone is sent what the robot would be."""

from __future__ import annotations

import math

import numpy as np

from control.belt_rule import B_CMD, BeltRule
from control.errors import TwincellError
from control.fk_core import tool_point
from twin.files.scene import Scene
from twin.plants.base import reference_shaper
from twin.sim import drive_core
from twin.sim.cell import Cell

__all__ = ["TwinPlant"]

_Q7_VEL_FILTER_S = 0.15  # time constant of the low-pass on the q7 velocity feed-forward [s]
_HELD = (0.0,) * 6  # the arm's command in an emergency stop (the kernel holds the last)


class TwinPlant:
    """:class:`twin.kinematic.Plant` on a PyBullet :class:`twin.cell.Cell`.

    Args:
        scene: A scene with ``[drives]`` (its ``twin`` settings).
        gui: Open PyBullet's window.
        shaped: Shape the references (False: they are shaped already, by the lockstep
            plant this twin is inside of).
    """

    def __init__(self, scene: Scene, gui: bool = False, shaped: bool = True) -> None:
        if scene.twin is None:
            raise TwincellError(
                f"{scene.path}: a dynamic run needs the [drives] table; "
                "add it or run with --kinematic"
            )
        self.cell = Cell(scene, scene.twin, gui)
        self.shaper = reference_shaper(scene) if shaped else None  # (None: no [lockstep])
        self.gui = gui
        self.dynamic = True
        self.stop_reason: str | None = None
        self.ends_on: frozenset[str] = frozenset()
        self.wall_clock = False
        self.feedback_age_periods = 0
        self.dt_s = scene.control.dt_s
        self.substeps = round(self.dt_s / scene.twin.physics_dt_s)
        self._q: list[float] = [0.0] * 7
        self._sensed: tuple[tuple[float, ...], tuple[float, ...]] = ((0.0,) * 7, (0.0,) * 7)
        # the readings (Cell.readings) of the sensed state, of the physics steps after the
        # period's first, and of the told bodies: written in place, a period after another
        size = drive_core.READINGS_SIZE[self.cell.layout]
        self._readings, self._later, self._told = np.zeros(size), np.zeros(size), np.zeros(size)
        self._rail = scene.axis.kind == "rail"
        self._q_start = 1 if self._rail else 0  # q1 in the world's order (Cell.layout)
        self._G = self.cell.geom.ik_array
        drives = self.cell.drives  # their state's rows, views kept for the log's row
        self._volts, self._amps = drives.voltage_V, drives.current_A
        self._h_dt = self.dt_s / self.substeps
        # the references between periods (twin.sim.drive_core.REF_*), the limits, the
        # command, in one array (drive_core.twin_views); the command's last two cells
        # (CMD_DT, CMD_GAIN): the relay's velocity steps are low-passed before they feed
        # the q7 loop forward
        self._T = np.zeros(drive_core.N_TWIN)
        self._ref, lo, hi, self._cmd = drive_core.twin_views(self._T)
        self._cmd[drive_core.CMD_DT] = self.dt_s
        self._cmd[drive_core.CMD_GAIN] = min(1.0, self.dt_s / _Q7_VEL_FILTER_S)
        # The joints stop at their limits, as the robot's own controller stops them
        # there: a reference past a limit (a wrap the IK makes at +-pi, say) is held at it.
        lo[:], hi[:] = scene.limits.lower, scene.limits.upper
        # a conveyor's belt follows its reference through the motor's rule, as the board's
        # firmware has it (the drive file's limits: control.belt_rule)
        drive = scene.twin.q7_drive if scene.axis.kind == "conveyor" else None
        self.belt_rule = (
            None
            if drive is None
            else BeltRule(
                drive.speed_max_m_s,
                drive.reference_accel_m_s2,
                drive.reversal_min_s,
                drive.reversal_speed_m_s,
            )
        )

    def start(self, q: tuple[float, ...], q7_m: float) -> None:
        self.cell.reset(tuple(q), q7_m)
        if self.shaper is not None:
            self.shaper.reset(q)
        self._ref[:] = 0.0
        self._ref[drive_core.REF_LAST] = [*q, q7_m]
        if self.belt_rule is not None:
            self.belt_rule.start(q7_m)
        self.measure()

    def measure(self) -> tuple[list[float], float]:
        self._sensed = self.cell.sense()
        # the sensed state's readings: the drives' first physics step's, the tool's
        self.cell.readings(*self._sensed, out=self._readings)
        q = self._sensed[0]
        self._q = [*q[1:], q[0]] if self._rail else list(q)
        return self._q[:6], self._q[6]

    def last_q(self) -> list[float]:
        """q1..q6 as last measured [rad] (no new reading)."""
        return self._q[:6]

    def last_q7(self) -> float:
        """q7 as last measured [m] (no new reading)."""
        return self._q[6]

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        """The control period's physics periods: the drives follow ``q_ref`` (None: the
        emergency stop, held where the references last were) and q7's reference and
        velocity (:func:`twin.sim.drive_core.physics_step`, one call each)."""
        cell, d = self.cell, self.cell.drives
        cmd = self._cmd
        if q_ref is not None and self.shaper is not None:
            q_ref = self.shaper.step(q_ref)
        cmd[:6] = q_ref or _HELD
        if self.belt_rule is not None:  # (the rule's way over the period, as a line)
            start = self.belt_rule.state[B_CMD]
            end, _ = self.belt_rule.follow(q7_ref_m, self.dt_s)
            q7_ref_m, q7_vel_m_s = start, (end - start) / self.dt_s
        cmd[drive_core.CMD_Q7] = q7_ref_m
        cmd[drive_core.CMD_V7] = q7_vel_m_s
        cmd[drive_core.CMD_STOP] = 1.0 if q_ref is None else 0.0
        told = d.needs_model and cell.told_differs
        for sub in range(self.substeps):
            if sub == 0:
                q, qd = self._sensed
                plant = self._readings
            else:
                q, qd = cell.sense()
                plant = cell.readings(q, qd, out=self._later)
            tau = drive_core.physics_step(
                d.W, self._T, sub, sub * self._h_dt, plant,
                cell.readings(q, qd, True, self._told) if told else plant, cell.layout,
            )  # fmt: skip
            cell.apply_world(tau)
        if self.gui:  # the window shows the part riding the belt
            cell.place_parts(cell.state()[0][6])

    def add_part(self, mesh_file, rgba) -> int:
        """A part the camera saw (see :meth:`Cell.add_part`)."""
        return self.cell.add_part(mesh_file, rgba)

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        """Part ``index`` arrives, the axis at ``q7_m`` (see :meth:`Cell.show_part`)."""
        self.cell.show_part(index, q7_m)

    def tcp_base(self) -> tuple[float, float, float]:
        """The actual TCP in the arm's base frame [m] as last measured: the forward
        kinematics of the measured joints (the point PyBullet's link state gives of the
        same rigid links, :meth:`Cell.tcp_base`, to its rounding; a fifth of the cost)."""
        return tool_point(self._G, self._readings, self._q_start)

    def spare_s(self) -> float:
        return math.inf  # (simulated time: nothing waits)

    def voltages(self) -> list[float]:
        return self._volts.tolist()

    def currents(self) -> list[float]:
        return self._amps.tolist()

    def finish(self, reason: str | None) -> None:
        pass  # nothing outside the process moves

    def feedback_tcp_base(self) -> None:
        return None

    def log_columns(self) -> dict[str, float]:
        return {}

    def close(self) -> None:
        self.cell.close()
