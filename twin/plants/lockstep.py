"""Lockstep: the real robot and conveyor (or their emulators) and the twin driven by the
same references, period by period, with a divergence monitor that ends the motion safely.

Each controller period (7.1 ms): the control cycle's references go to the robot (in the
controller's joints, through the robot description's joint map), to the conveyor board
(q7) and to the twin; the robot's feedback, the board's measured q7 and the twin's state
come back and are compared (:class:`twin.plants.monitor.DivergenceMonitor`). The loop
holds its period on the monotonic clock, under SCHED_FIFO with its memory locked where
the OS permits (:mod:`hardware.realtime`). The cycle is fed the arm as the twin measures
it and q7 as the board measures it (the part rides the real belt), between the encoder's
counts as the twin's belt moves (:mod:`twin.plants.belt`); without a board, the twin's q7.
Either device may be absent: a robot alone, or a conveyor alone.

The robot starts wherever it stands (:mod:`twin.plants.start`): the plant reads it, puts
the twin there, and brings both to the path's start in joint space.

What is sent is shaped once for both (:class:`control.shaping.JointShaper`): inside the
joint limits, the joints' speeds and an acceleration limit; the robot and the twin get
the same command, so their divergence measures the hardware, not the shaping. Every way a
run ends (the path's end, the boundary, a joint limit, a divergence, a device's fault, an
exception, Ctrl-C, SIGTERM) goes through :meth:`LockstepPlant.finish`: one decelerating
stop within that acceleration, a few periods held at rest, then the end packet. A lost
link ends without motion (there is nothing to send to).
"""

from __future__ import annotations

import gc
import math
import sys

import numpy as np

from control.errors import TwincellError
from control.kinematics import fk
from hardware.clock import SPIN_S, PeriodClock
from hardware.conveyor import ConveyorError, ConveyorLink
from hardware.devices import Device
from hardware.melfa import LinkLostError, MelfaLink
from hardware.realtime import (
    DEFAULT_PRIORITY,
    RealtimeState,
    enter_realtime,
    leave_realtime,
    lower_helpers,
    raise_helpers,
    stolen_s,
)
from hardware.stalls import StallWitness
from twin.files.scene import Scene
from twin.files.tables import DivergenceSettings
from twin.plants.base import reference_shaper
from twin.plants.belt import BeltObserver
from twin.plants.lockstep_report import _LockstepReport
from twin.plants.monitor import DivergenceMonitor
from twin.plants.start import SETTLE_S, StartError, check_stance, joint_move
from twin.plants.twin import TwinPlant
from twin.signals import signals_as_flag

__all__ = ["DivergenceSettings", "LockstepPlant", "StartError"]

_HOLD_PERIODS = 3  # at rest after the stop, before the end packet
_REPLY_RESERVE_S = 0.0025  # kept of a period for the twin's step and the next computing
_REPLY_MIN_WAIT_S = 0.001
_AFTER_UPKEEP_S = 0.0015  # a period's work after its upkeep: the record, the shaping
_STOP_MAX_S = 5.0  # a stop longer than this would be a bug: it ends anyway


class LockstepPlant(_LockstepReport):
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
        self.twin = TwinPlant(scene, shaped=False)
        self.clock = PeriodClock(scene.control.dt_s)
        self.dynamic = True
        self.stop_reason: str | None = None
        self.realtime = RealtimeState(requested=realtime)
        self._want_realtime = (realtime, priority)
        self._helpers: list[tuple[int, int, int]] = []  # the threads raised with the loop
        self.ends_on = frozenset({"joint_limit"})
        self.wall_clock = True
        # the reply read in a period's actuate reports the arm at that command's tick,
        # the feedback's lag before the next period's measurement
        self.feedback_age_periods = self.settings.feedback_lag_periods
        self._switch: float | None = None
        self._signals = None  # (twin.signals' flag while the loop runs)
        self._robot_q: list[float] | None = None
        self._robot_fresh = False  # this period's reply came
        self._last_J: list[float] | None = None
        self._q7_cmd: float | None = None
        self._board_state: object = None  # the board's state last compared
        self._commanding = False  # the shaper holds the robot's pose: commands may go
        self._misses_seen = 0
        self._miss_times: list[float] = []  # when each missed communication was reported
        self.miss_periods: dict[str, int] = {}  # the controller's missed periods by cause
        self.miss_log: list[dict[str, object]] = []  # and one by one (summary.json)
        self._unjudged: list[tuple[int, float, float, float]] = []  # (see _note_miss)
        self.witness = StallWitness()  # the machine's own stalls, a miss's judge
        robot = scene.robot
        dt = scene.control.dt_s
        self._step_max = [v * dt for v in robot.qd_max_rad_s]
        self.shaper = reference_shaper(scene, hardware=True)  # (the twin inside: as sent)
        self._stolen_at_start: float | None = None
        self.stop: dict[str, object] | None = None
        self.stopped_at_packet: int | None = None  # requests sent when the stop was called
        self._board_counters = None  # the conveyor board's Diagnostics, read at the end
        self.belt = BeltObserver()  # q7 as the cycle is fed it (twin.plants.belt)

    @property
    def warnings(self) -> int:
        """Periods past a warning threshold."""
        return self.monitor.warnings

    # --- Plant ---------------------------------------------------------------------

    def start(self, q_start: tuple[float, ...], q7_m: float) -> None:
        self._enter_loop()
        self.belt.reset()
        if self.conveyor is not None:
            lim = self.scene.limits
            try:
                if self.settings.belt_home_q7_m is not None:
                    self.conveyor.home(self.settings.belt_home_q7_m)
                self.conveyor.start(q7_m, lim.lower[6], lim.upper[6])
            except ConveyorError as e:
                raise StartError(f"the conveyor: {e}") from e
        if self.link is None:
            self.twin.start(q_start, q7_m)
            self.shaper.reset(q_start)
            self._commanding = True
            self._bring(q_start, q_start, q7_m)
            return
        J_now = self.link.start()
        q_now = self.map.to_model(J_now).tolist()
        robot = self.scene.robot
        check_stance(q_now, robot.q_min_rad, robot.q_max_rad)
        self.twin.start(tuple(q_now), q7_m)
        self.shaper.reset(q_now)
        self._commanding = True
        self._last_J = list(J_now)
        self._bring(tuple(q_now), q_start, q7_m)

    def _enter_loop(self) -> None:
        """The stall witness; real-time scheduling; the interpreter tuned for the loop:
        no cyclic garbage collector's pauses (reference counting frees what the loop
        makes), an emulator thread of this process given the interpreter within 0.2 ms."""
        self.witness.start()
        wanted, priority = self._want_realtime
        self.realtime = enter_realtime(priority, requested=wanted)
        if self.realtime.fifo:  # (the interpreter's lock's other holders: see HELPER_PRIORITY)
            self._helpers = raise_helpers()
        self._stolen_at_start = stolen_s()
        # the run's signals as a flag (twin.signals), which the case loop ends on at a
        # period's start: never an exception raised wherever the loop happens to be
        self._signals = signals_as_flag()
        self._signals.__enter__()
        gc.collect()
        gc.disable()
        if any(d is not None and d.emulated for d in (self.robot, self.conveyor_device)):
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(2e-4)

    def _bring(self, q_from: tuple[float, ...], q_to: tuple[float, ...], q7_m: float) -> None:
        """The joint-space move to the path's start, then the settling time. The belt's
        motor is switched on here, a period before its first command: the robot's link
        and the twin started first, however long they took, would have tripped the
        board's watchdog."""
        settle = math.ceil(SETTLE_S / self.scene.control.dt_s)
        frac = self.settings.bring_speed_frac
        if self.conveyor is not None:
            try:
                self.conveyor.enable()
            except ConveyorError as e:
                raise StartError(f"the conveyor: {e}") from e
        self.clock.start()
        for q_move in joint_move(q_from, q_to, self._step_max, frac, settle):
            q = tuple(self.shaper.step(q_move))
            self.clock.wait()  # the command goes out on the period's tick
            q_twin, q7_twin = self.twin.measure()  # now, when the replies are read too
            if self.link is not None:
                self._send(q)
            self._command_conveyor(q7_m)
            self.twin.actuate(q, q7_m, 0.0)
            # The servo's lag shows while the joints move fast: only stop thresholds here.
            self._compare(q_twin, q7_twin, warn=False)
            if self.stop_reason:
                raise StartError(f"while bringing the cell to the start: {self.stop_reason}")
        self.monitor.reset_figures()  # the figures are the path's

    def measure(self) -> tuple[list[float], float]:
        q, q7 = self.twin.measure()
        if self.conveyor is not None:  # the belt between the encoder's counts
            q7 = self.belt.update(q7, self.conveyor.q7_m())
        return q, q7

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        # The twin as measured at this period's start, the robot as its reply to this
        # period's command reports it: the same instant, give or take the link.
        q_twin = self.twin.last_q()
        q7_twin = self.twin.last_q7()
        q = tuple(self.shaper.step(q_ref) if q_ref is not None else self.shaper.stop_step())
        self.clock.probe()  # the machine's speed at three points of the work (its judge)
        # The command goes out on the period's tick, whatever the period's computing took
        # before it: the controller sees one command in each of its cycles.
        self.clock.wait()
        if self.stop_reason is None:
            if self.link is not None:
                self._send(q)
            self._command_conveyor(q7_ref_m)
        self.clock.probe()
        self.twin.actuate(q, q7_ref_m, q7_vel_m_s)
        self._compare(q_twin, q7_twin)
        self.clock.probe()

    def finish(self, reason: str | None) -> None:
        """The decelerating stop (within the shaping's acceleration limit), held at rest
        for a few periods, then the end packet and the belt's motor off. Without a link
        (lost, or no robot) the robot gets nothing; before the first command (a start
        that failed) nothing moves."""
        if self.stop is not None:
            return
        why = self.stop_reason or reason or "the path's end"
        self.stop_reason = self.stop_reason or reason
        periods = 0
        start_q = list(self._robot_q) if self._robot_q is not None else None
        run_peaks = (self.shaper.peak_accel_ratio, self.shaper.peak_speed_ratio)
        self.shaper.peak_accel_ratio = self.shaper.peak_speed_ratio = 0.0
        if self._commanding:
            q7 = self._q7_cmd
            limit = math.ceil(_STOP_MAX_S / self.scene.control.dt_s)
            while periods < limit and (not self.shaper.at_rest or periods == 0):
                self._stop_period(self.shaper.stop_step(), q7)
                periods += 1
            for _ in range(_HOLD_PERIODS):
                self._stop_period(list(self.shaper.q), q7)
        travel = None
        if start_q is not None and self._robot_q is not None:
            travel = max(abs(a - b) for a, b in zip(self._robot_q, start_q, strict=True))
        self.stop = {
            "reason": why,
            "periods": periods,
            "peak_accel_ratio": round(self.shaper.peak_accel_ratio, 6),
            "peak_speed_ratio": round(self.shaper.peak_speed_ratio, 6),
            "robot_travel_rad": None if travel is None else round(travel, 6),
        }
        self.shaper.peak_accel_ratio = max(run_peaks[0], self.shaper.peak_accel_ratio)
        self.shaper.peak_speed_ratio = max(run_peaks[1], self.shaper.peak_speed_ratio)
        if self.link is not None and not self.link.ended:
            self.link.end()
        self._judge_misses(final=True)
        if self.conveyor is not None:
            self.conveyor.stop()
            # the board's own counters, for the record (the loop is over: it may wait)
            self._board_counters = self.conveyor.diagnostics()

    def _stop_period(self, q: list[float], q7_m: float | None) -> None:
        """One period of the stop: the command to the robot (while its link lasts), the
        conveyor held where its reference was, the twin alike."""
        self.clock.wait()
        if self.link is not None and not self.link.ended:
            self._send(tuple(q), stopping=True)
        if q7_m is not None and self.conveyor is not None:
            self._command_conveyor(q7_m, stopping=True)
        self.twin.actuate(tuple(q), q7_m if q7_m is not None else self.twin.last_q7(), 0.0)
        self.twin.measure()

    def feedback_tcp_base(self) -> np.ndarray | None:
        return None if self._robot_q is None else fk(self.scene.robot.geometry, self._robot_q).r

    def spare_s(self) -> float:
        """To the next tick, less the spin before it and the period's work after the
        upkeep (its record, the shaping): what may wait uses only that."""
        return self.clock.until_next() - SPIN_S - _AFTER_UPKEEP_S

    def tcp_base(self) -> tuple[float, float, float]:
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

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        self.twin.show_part(index, q7_m)

    def add_part(self, mesh_file, rgba) -> int:
        return self.twin.add_part(mesh_file, rgba)

    # --- the devices -------------------------------------------------------------------

    def _send(self, q: tuple[float, ...], stopping: bool = False) -> None:
        """The shaped command to the robot; its feedback and counters kept."""
        J = self.map.to_controller(q).tolist()
        # the reply is awaited while the period's rest can still be done before the next
        # tick (at most the link's two periods): a lost reply costs one period's
        # feedback, not the controller a cycle without a command
        wait = max(self.clock.until_next() - _REPLY_RESERVE_S, _REPLY_MIN_WAIT_S)
        try:
            fb = self.link.move(J, timeout_s=wait)
        except LinkLostError as e:
            self._stop(str(e))
            return
        self._last_J = J
        # a period without its reply is not compared: the last feedback is a period or
        # more old, and while the joints move fast that alone would look like divergence
        self._robot_fresh = fb is not None
        if fb is not None:
            self._robot_q = self.map.to_model(fb).tolist()
        counters = self.link.last_reply
        if counters is not None:
            self.monitor.columns["robot_ccount"] = counters.ccount
            self.monitor.columns["robot_tcount"] = counters.tcount
        self._controller_misses(stopping)

    def _command_conveyor(self, q7_ref_m: float, stopping: bool = False) -> None:
        if self.conveyor is None:
            return
        self._q7_cmd = q7_ref_m
        try:
            self.conveyor.command(q7_ref_m)
        except ConveyorError as e:
            if not stopping:
                self._stop(f"the conveyor: {e}")

    def _stop(self, reason: str) -> None:
        """The motion must end (the case loop ends it, through :meth:`finish`)."""
        if self.stop_reason is None:
            self.stop_reason = reason
            self.stopped_at_packet = self.link.stats.sent if self.link is not None else None

    def _compare(self, q_twin: list[float], q7_twin: float, warn: bool = True) -> None:
        robot_q = self._robot_q if self.link is not None and self._robot_fresh else None
        board_q7, share = None, 0.0
        if self.conveyor is not None:
            board_q7, state = self.conveyor.q7_m(), self.conveyor.state
            share = self._board_share(state)
        reason = self.monitor.compare(robot_q, q_twin, board_q7, q7_twin, warn, share)
        if reason is not None:
            self._stop(reason)

    def close(self) -> None:
        gc.enable()
        self.witness.close()
        lower_helpers(self._helpers)
        self._helpers = []
        leave_realtime(self.realtime)
        if self._signals is not None:
            self._signals.__exit__(None, None, None)
            self._signals = None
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
