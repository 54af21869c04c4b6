"""Lockstep: the real robot and conveyor (or their emulators) and the twin driven by the
same references, period by period, with a divergence monitor that ends the motion safely.

Each controller period (7.1 ms): the control cycle's references go to the robot (in the
controller's joints, through the robot description's joint map), to the conveyor board
(q7) and to the twin; the robot's feedback, the board's measured q7 and the twin's state
come back and are compared (:class:`twin.plants.monitor.DivergenceMonitor`). The loop
holds its period on the monotonic clock, under SCHED_FIFO with its memory locked where
the OS permits (:mod:`hardware.realtime`). The cycle is fed the arm as the twin measures
it and q7 as the board measures it (the part rides the real belt); without a board, the
twin's q7. Either device may be absent: a robot alone, or a conveyor alone.

The robot starts wherever it stands (:mod:`twin.plants.start`): the plant reads it, puts
the twin there, and brings both to the path's start in joint space.
"""

from __future__ import annotations

import gc
import math
import sys

import numpy as np

from control.errors import TwincellError
from hardware.clock import PeriodClock
from hardware.conveyor import ConveyorError, ConveyorLink
from hardware.devices import Device
from hardware.melfa import LinkLostError, MelfaLink
from hardware.realtime import (
    DEFAULT_PRIORITY,
    RealtimeState,
    enter_realtime,
    leave_realtime,
)
from twin.files.scene import Scene
from twin.files.tables import DivergenceSettings
from twin.plants.monitor import DivergenceMonitor
from twin.plants.start import SETTLE_S, StartError, check_stance, joint_move
from twin.plants.twin import TwinPlant

__all__ = ["DivergenceSettings", "LockstepPlant", "StartError"]


class LockstepPlant:
    """The robot, the conveyor and the twin as one :class:`twin.plants.base.Plant`.

    The cycle's measurements are the twin's arm and the board's q7 (the twin's without a
    board); the robot and the board follow the same references and are watched.
    ``stop_reason`` is set (and the motion held) when either diverges from the twin past
    a stop threshold, or a link is lost, or the board faults or resets.

    Args:
        scene: The cell.
        robot: The robot (from :func:`hardware.devices.open_robot`), or None.
        conveyor: The conveyor board (:func:`hardware.devices.open_conveyor`), or None.
        settings: The divergence thresholds (default: the scene's ``[lockstep]``).
        realtime: Run the loop under SCHED_FIFO with memory locked where permitted.
        priority: Its SCHED_FIFO priority (1..99).
    """

    def __init__(
        self,
        scene: Scene,
        robot: Device[MelfaLink] | None = None,
        conveyor: Device[ConveyorLink] | None = None,
        settings: DivergenceSettings | None = None,
        realtime: bool = True,
        priority: int = DEFAULT_PRIORITY,
    ):
        if robot is None and conveyor is None:
            raise TwincellError("lockstep needs a robot, a conveyor, or both")
        if robot is not None and scene.robot.joint_map is None:
            raise TwincellError(f"{scene.robot.path}: no [controller] joint map for a real robot")
        self.scene = scene
        self.robot = robot
        self.conveyor_device = conveyor
        self.link = robot.driver if robot is not None else None
        self.conveyor = conveyor.driver if conveyor is not None else None
        self.settings = settings or scene.lockstep or DivergenceSettings()
        self.monitor = DivergenceMonitor(self.settings, scene.robot.geometry)
        self.map = scene.robot.joint_map
        self.twin = TwinPlant(scene)
        self.clock = PeriodClock(scene.control.dt_s)
        self.dynamic = True
        self.stop_reason: str | None = None
        self.realtime = RealtimeState(requested=realtime)
        self._want_realtime = (realtime, priority)
        self._switch: float | None = None
        self._robot_q: list[float] | None = None
        self._last_J: list[float] | None = None
        self._step_max = [v * scene.control.dt_s for v in scene.robot.qd_max_rad_s]

    @property
    def warnings(self) -> int:
        """Periods past a warning threshold."""
        return self.monitor.warnings

    # --- Plant ---------------------------------------------------------------------

    def start(self, q_start: tuple[float, ...], q7_m: float) -> None:
        self._enter_loop()
        if self.conveyor is not None:
            lim = self.scene.limits
            try:
                self.conveyor.start(q7_m, lim.lower[6], lim.upper[6])
            except ConveyorError as e:
                raise StartError(f"the conveyor: {e}") from e
        if self.link is None:
            self.twin.start(q_start, q7_m)
            self._bring(q_start, q_start, q7_m)
            return
        J_now = self.link.start()
        q_now = self.map.to_model(J_now).tolist()
        robot = self.scene.robot
        check_stance(q_now, robot.q_min_rad, robot.q_max_rad)
        self.twin.start(tuple(q_now), q7_m)
        self._last_J = list(J_now)
        self._bring(tuple(q_now), q_start, q7_m)

    def _enter_loop(self) -> None:
        """Real-time scheduling, and the interpreter tuned for the loop: the cyclic
        garbage collector's pauses (tens of ms on a full collection) would miss periods
        (reference counting frees what the loop makes), and an emulator thread of this
        process gets the interpreter within 0.2 ms, not the default 5."""
        wanted, priority = self._want_realtime
        self.realtime = enter_realtime(priority, requested=wanted)
        gc.collect()
        gc.disable()
        if any(d is not None and d.emulated for d in (self.robot, self.conveyor_device)):
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(2e-4)

    def _bring(self, q_from: tuple[float, ...], q_to: tuple[float, ...], q7_m: float) -> None:
        """The joint-space move to the path's start, then the settling time."""
        settle = math.ceil(SETTLE_S / self.scene.control.dt_s)
        frac = self.settings.bring_speed_frac
        self.clock.start()
        for q in joint_move(q_from, q_to, self._step_max, frac, settle):
            q_twin, q7_twin = self.twin.measure()  # now, when the replies are read too
            if self.link is not None:
                self._send(q)
            self._command_conveyor(q7_m)
            self.twin.actuate(q, q7_m, 0.0)
            # The servo's lag shows while the joints move fast: only stop thresholds here.
            self._compare(q_twin, q7_twin, warn=False)
            self.clock.wait()
            if self.stop_reason:
                raise StartError(f"while bringing the cell to the start: {self.stop_reason}")
        self.monitor.reset_figures()  # the figures are the path's

    def measure(self) -> tuple[list[float], float]:
        q, q7 = self.twin.measure()
        if self.conveyor is not None:
            q7_board = self.conveyor.q7_m()
            if q7_board is not None:
                q7 = q7_board
        return q, q7

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        # The twin as measured at this period's start, the robot as its reply to this
        # period's command reports it: the same instant, give or take the link.
        q_twin = self.twin.last_q()
        q7_twin = self.twin.last_q7()
        if self.stop_reason is None:
            if self.link is not None:
                self._send(q_ref if q_ref is not None else tuple(self.map.to_model(self._last_J)))
            self._command_conveyor(q7_ref_m)
        self.twin.actuate(q_ref, q7_ref_m, q7_vel_m_s)
        self._compare(q_twin, q7_twin)
        self.clock.wait()

    def tcp_base(self) -> np.ndarray:
        return self.twin.tcp_base()

    def voltages(self) -> list[float]:
        return self.twin.voltages()

    def currents(self) -> list[float]:
        return self.twin.currents()

    def log_columns(self) -> dict[str, float]:
        """The robot's joints as it reports them [rad], their largest difference [rad]
        and TCP distance [mm] to the twin, the board's q7 [m] and its distance from the
        twin's [mm] (absent for a device that is absent)."""
        return self.monitor.columns

    def render(self) -> np.ndarray:
        return self.twin.render()

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        self.twin.show_part(index, q7_m)

    # --- the devices -------------------------------------------------------------------

    def _send(self, q: tuple[float, ...]) -> None:
        J = self.map.to_controller(q).tolist()
        prev = self._last_J
        # never ask a joint for more than its speed allows in one period
        for j in range(6):
            if abs(J[j] - prev[j]) > self._step_max[j]:
                J[j] = prev[j] + math.copysign(self._step_max[j], J[j] - prev[j])
        try:
            fb = self.link.move(J)
        except LinkLostError as e:
            self._stop(str(e))
            return
        self._last_J = J
        if fb is not None:
            self._robot_q = self.map.to_model(fb).tolist()

    def _command_conveyor(self, q7_ref_m: float) -> None:
        if self.conveyor is None:
            return
        try:
            self.conveyor.command(q7_ref_m)
        except ConveyorError as e:
            self._stop(f"the conveyor: {e}")

    def _stop(self, reason: str) -> None:
        if self.stop_reason is not None:
            return
        self.stop_reason = reason
        if self.conveyor is not None:
            self.conveyor.stop()
        if self.link is not None and not self.link.ended:
            for _ in range(3):  # hold where it is for a few periods, then end
                try:
                    self.link.move(self._last_J)
                except LinkLostError:
                    break
            self.link.end()

    def _compare(self, q_twin: list[float], q7_twin: float, warn: bool = True) -> None:
        robot_q = self._robot_q if self.link is not None else None
        board_q7 = self.conveyor.q7_m() if self.conveyor is not None else None
        reason = self.monitor.compare(robot_q, q_twin, board_q7, q7_twin, warn)
        if reason is not None:
            self._stop(reason)

    def report(self) -> dict[str, object]:
        """The lockstep's figures for summary.json."""
        m = self.monitor
        out: dict[str, object] = {
            "stop_reason": self.stop_reason,
            "warning_periods": m.warnings,
            "late_cycles": len(self.clock.late),
            "missed_periods": self.clock.missed,
            "realtime": self.realtime.summary(),
        }
        if self.link is not None:
            st = self.link.stats
            out["max_joint_diff_rad"] = round(m.max_joint_diff_rad, 6)
            out["max_tcp_diff_mm"] = round(m.max_tcp_diff_m * 1000.0, 4)
            out["packets"] = {
                "sent": st.sent,
                "received": st.received,
                "lost": st.lost,
                "late": st.late,
                "foreign": st.foreign,
                "garbage": st.garbage,
            }
        if self.conveyor is not None:
            cs = self.conveyor.stats
            out["conveyor"] = {
                "board": self.conveyor.version,
                "max_q7_diff_mm": round(m.max_q7_diff_m * 1000.0, 4),
                "lines_sent": cs.sent,
                "states": cs.states,
                "refused": cs.refused,
                "garbage": cs.garbage,
                "log": self.conveyor.log[-20:],
            }
        return out

    def close(self) -> None:
        gc.enable()
        leave_realtime(self.realtime)
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
        try:
            if self.link is not None and not self.link.ended:
                self.link.end()
        finally:
            for device in (self.robot, self.conveyor_device):
                if device is not None:
                    device.close()
            self.twin.close()
