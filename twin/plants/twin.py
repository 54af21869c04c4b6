"""The twin as the plant of a run: the cell's sensors give the measured q7 and the
actual arm; the drives' controllers follow the control cycle's references."""

from __future__ import annotations

import numpy as np

from control.errors import TwincellError
from twin.files.scene import Scene
from twin.sim import drive_core
from twin.sim.cell import Cell, wrap_pi

__all__ = ["TwinPlant"]

_Q7_VEL_FILTER_S = 0.15  # time constant of the low-pass on the q7 velocity feed-forward [s]


class TwinPlant:
    """:class:`twin.kinematic.Plant` on a PyBullet :class:`twin.cell.Cell`.

    Args:
        scene: A scene with ``[drives]`` (its ``twin`` settings).
        gui: Open PyBullet's window.
    """

    def __init__(self, scene: Scene, gui: bool = False) -> None:
        if scene.twin is None:
            raise TwincellError(
                f"{scene.path}: a dynamic run needs the [drives] table; "
                "add it or run with --kinematic"
            )
        self.cell = Cell(scene, scene.twin, gui)
        self.gui = gui
        self.dynamic = True
        self.stop_reason: str | None = None
        self.ends_on: frozenset[str] = frozenset()
        self.wall_clock = False
        self.dt_s = scene.control.dt_s
        self.substeps = round(self.dt_s / scene.twin.physics_dt_s)
        self._q: list[float] = [0.0] * 7
        self._qd: list[float] = [0.0] * 7
        self._prev_ref: list[float] = [0.0] * 7
        self._prev_qd_ref: list[float] = [0.0] * 7
        self._q7_vel = 0.0
        # The joints stop at their limits, as the robot's own controller stops them
        # there: a reference past a limit (a wrap the IK makes at +-pi, say) is held at it.
        self._lo = np.array(scene.limits.lower, dtype=float)
        self._hi = np.array(scene.limits.upper, dtype=float)

    def start(self, q: tuple[float, ...], q7_m: float) -> None:
        self.cell.reset(tuple(q), q7_m)
        self._prev_ref = [*q, q7_m]
        self._prev_qd_ref = [0.0] * 7
        self._q7_vel = 0.0
        self.measure()

    def measure(self) -> tuple[list[float], float]:
        self._q, self._qd = self.cell.state()
        return self._q[:6], self._q[6]

    def last_q(self) -> list[float]:
        """q1..q6 as last measured [rad] (no new reading)."""
        return self._q[:6]

    def last_q7(self) -> float:
        """q7 as last measured [m] (no new reading)."""
        return self._q[6]

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        dt = self.dt_s
        prev = self._prev_ref
        if q_ref is None:  # emergency stop: hold where the references last were
            q_ref = tuple(prev[:6])
        # The relay's velocity steps (often every period while it chatters), low-passed
        # before they feed the q7 loop forward.
        self._q7_vel += (q7_vel_m_s - self._q7_vel) * min(1.0, dt / _Q7_VEL_FILTER_S)
        qd_ref = [wrap_pi(q_ref[j] - prev[j]) / dt for j in range(6)] + [self._q7_vel]
        qdd_ref = [(qd_ref[j] - self._prev_qd_ref[j]) / dt for j in range(6)] + [0.0]
        self._prev_ref = [*q_ref, q7_ref_m]
        self._prev_qd_ref = qd_ref
        cell, d = self.cell, self.cell.drives
        q, qd = self._q, self._qd
        ref = np.array([*q_ref, q7_ref_m])
        qd_ref_a, qdd_ref_a = np.array(qd_ref), np.array(qdd_ref)
        h_dt = dt / self.substeps
        for sub in range(self.substeps):
            if sub:
                q, qd = cell.state()
            M, h = cell.model(q, qd)
            Mt, ht = cell.told_model(q, qd, (M, h)) if d.needs_model else (M, h)
            tau = drive_core.substep(
                d.P, d.S, d.X, d.F, ref, qd_ref_a, qdd_ref_a, sub * h_dt, self._lo, self._hi,
                np.asarray(q), np.asarray(qd), M, h, Mt, ht,
            )  # fmt: skip
            cell.apply(tau)
        if self.gui:  # the window shows the part riding the belt
            cell.place_parts(cell.state()[0][6])

    def add_part(self, mesh_file, rgba) -> int:
        """A part the camera saw (see :meth:`Cell.add_part`)."""
        return self.cell.add_part(mesh_file, rgba)

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        """Part ``index`` arrives, the axis at ``q7_m`` (see :meth:`Cell.show_part`)."""
        self.cell.show_part(index, q7_m)

    def tcp_base(self) -> tuple[float, float, float]:
        return self.cell.tcp_base(self._q[6])

    def voltages(self) -> list[float]:
        return list(self.cell.drives.voltage_V)

    def currents(self) -> list[float]:
        return list(self.cell.drives.current_A)

    def finish(self, reason: str | None) -> None:
        pass  # nothing outside the process moves

    def feedback_tcp_base(self) -> None:
        return None

    def log_columns(self) -> dict[str, float]:
        return {}

    def close(self) -> None:
        self.cell.close()
