"""Lockstep: the real robot and conveyor (or their emulators) and the twin driven by the
same references, period by period, with a divergence monitor that ends the motion safely.

Each controller period (7.1 ms): the control cycle's references go to the robot (in the
controller's joints, through the robot description's joint map), to the conveyor board
(q7) and to the twin; the robot's feedback, the board's measured q7 and the twin's state
come back and are compared joint by joint, at the TCP and on q7. The loop holds its
period on the monotonic clock. The cycle is fed the arm as the twin measures it and q7
as the board measures it (the part rides the real belt); without a board, the twin's q7.
Either device may be absent: a robot alone, or a conveyor alone.

The robot starts wherever it stands: the runner reads it, puts the twin there, and brings
both to the path's start in joint space at a fraction of the joints' speeds, refusing a
start outside the joint limits.
"""

from __future__ import annotations

import gc
import math
import sys

import numpy as np

from control.errors import TwincellError
from control.kinematics import fk
from hardware.clock import PeriodClock
from hardware.conveyor import ConveyorError, ConveyorLink
from hardware.conveyor_emulator import BeltModel, ConveyorEmulator
from hardware.melfa import LinkLostError, MelfaLink
from hardware.melfa_emulator import MelfaEmulator
from twin.dynamic import TwinPlant
from twin.scene import Scene
from twin.scene_twin import DivergenceSettings

__all__ = [
    "DivergenceSettings",
    "LockstepPlant",
    "StartError",
    "belt_model_for",
    "conveyor_emulator_for",
    "emulator_for",
]


def emulator_for(scene: Scene) -> MelfaEmulator:
    """An emulator of the scene's robot's controller (its joint ranges and speeds),
    started, the arm standing at the middle of the model's joint limits."""
    robot = scene.robot
    if robot.joint_map is None or robot.J_min_rad is None:
        raise TwincellError(f"{robot.path}: no [controller] table to emulate")
    # A standing pose inside the model's limits, in the controller's joints.
    q_home = [0.5 * (lo + hi) for lo, hi in zip(robot.q_min_rad, robot.q_max_rad, strict=True)]
    J_home = robot.joint_map.to_controller(q_home).tolist()
    emu = MelfaEmulator(
        J_home, robot.J_min_rad, robot.J_max_rad, robot.qd_max_rad_s, period_s=scene.control.dt_s
    )
    return emu.start()


def belt_model_for(scene: Scene) -> BeltModel:
    """The emulated conveyor's drive with the twin's q7 numbers (so the two can agree),
    at the board's 24 V supply."""
    d = scene.twin.drives
    return BeltModel(
        R_ohm=d.R_ohm[6],
        L_H=d.L_H[6],
        K_M_Nm_A=d.K_M_Nm_A[6],
        K_w_Vs_rad=d.K_w_Vs_rad[6],
        J_E_kg_m2=d.J_E_kg_m2[6],
        gear_ratio=d.gear_ratio,
        radius_m=d.axis_radius_m,
        mass_kg=scene.twin.axis_mass_kg,
        viscous_N_s_m=d.viscous[6],
        coulomb_N=d.coulomb[6],
    )


def conveyor_emulator_for(scene: Scene) -> ConveyorEmulator:
    """The conveyor's firmware on an emulated board driving the scene's belt, started
    (real time), the belt where the scene's q7 starts."""
    if scene.axis.kind != "conveyor":
        raise TwincellError(
            f"{scene.name}: its redundant axis is a {scene.axis.kind}, not a conveyor"
        )
    return ConveyorEmulator(belt_model_for(scene), speed=1.0).start()


_SETTLE_S = 0.5  # held at the path's start before the path begins [s]


class StartError(TwincellError):
    """The robot cannot be brought to the path's start safely."""


class LockstepPlant:
    """The robot, the conveyor and the twin as one plant of :func:`twin.kinematic.run_case`.

    The cycle's measurements are the twin's arm and the board's q7 (the twin's without a
    board); the robot and the board follow the same references and are watched.
    ``stop_reason`` is set (and the motion held) when either diverges from the twin past
    a stop threshold, or a link is lost, or the board faults or resets.

    Args:
        scene: The cell.
        link: The robot's link, or None for no robot.
        settings: The divergence thresholds (default: the scene's ``[lockstep]``).
        emulator: The robot's emulator, closed with the plant.
        conveyor: The conveyor board's link, or None for the twin's q7.
        conveyor_emulator: The board's emulator, closed with the plant.
    """

    def __init__(
        self,
        scene: Scene,
        link: MelfaLink | None,
        settings: DivergenceSettings | None = None,
        emulator: MelfaEmulator | None = None,
        conveyor: ConveyorLink | None = None,
        conveyor_emulator: ConveyorEmulator | None = None,
    ):
        if link is None and conveyor is None:
            raise TwincellError("lockstep needs a robot, a conveyor, or both")
        if link is not None and scene.robot.joint_map is None:
            raise TwincellError(f"{scene.robot.path}: no [controller] joint map for a real robot")
        self.scene = scene
        self.link = link
        self.emulator = emulator
        self.conveyor = conveyor
        self.conveyor_emulator = conveyor_emulator
        self.max_q7_diff_m = 0.0
        self._switch: float | None = None
        self.settings = settings or scene.lockstep or DivergenceSettings()
        self.map = scene.robot.joint_map
        self.twin = TwinPlant(scene)
        self.clock = PeriodClock(scene.control.dt_s)
        self.stop_reason: str | None = None
        self.warnings = 0
        self.max_joint_diff_rad = 0.0
        self.max_tcp_diff_m = 0.0
        self._robot_q: list[float] | None = None
        self._last_J: list[float] | None = None
        self._row = [math.nan] * 10
        step = [v * scene.control.dt_s for v in scene.robot.qd_max_rad_s]
        self._step_max = step

    # --- Plant ---------------------------------------------------------------------

    def start(self, q_start: tuple[float, ...], q7_m: float) -> None:
        # The cyclic garbage collector's pauses (tens of ms on a full collection) would
        # miss periods; reference counting frees what the loop makes, so it is off for
        # the run and back on at close().
        gc.collect()
        gc.disable()
        if self.emulator is not None:
            # The emulator is a thread of this process: let it have the interpreter
            # within 0.2 ms, not the default 5, or its replies wait on our computing.
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(2e-4)
        if self.conveyor is not None:
            lim = self.scene.limits
            try:
                self.conveyor.start(q7_m, lim.lower[6], lim.upper[6])
            except ConveyorError as e:
                raise StartError(f"the conveyor: {e}") from e
        if self.link is None:
            self.twin.start(q_start, q7_m)
            self._bring(q_start, q_start, q7_m, 1)
            return
        J_now = self.link.start()
        q_now = self.map.to_model(J_now).tolist()
        lo, hi = self.scene.robot.q_min_rad, self.scene.robot.q_max_rad
        for j in range(6):
            if not lo[j] - 1e-6 <= q_now[j] <= hi[j] + 1e-6:
                raise StartError(
                    f"the robot stands with q{j + 1} = {math.degrees(q_now[j]):.1f} deg, outside "
                    f"[{math.degrees(lo[j]):.0f}, {math.degrees(hi[j]):.0f}]; move it by hand"
                )
        self.twin.start(tuple(q_now), q7_m)
        self._last_J = list(J_now)
        # Joint-space move to the start at a fraction of the joints' speeds.
        frac = self.settings.bring_speed_frac
        n = max(
            1,
            math.ceil(
                max(abs(q_start[j] - q_now[j]) / (frac * self._step_max[j]) for j in range(6))
            ),
        )
        n = math.ceil(1.5 * n)  # the smoothstep's top speed is 1.5 times its mean
        self._bring(tuple(q_now), q_start, q7_m, n)

    def _bring(
        self, q_from: tuple[float, ...], q_to: tuple[float, ...], q7_m: float, n: int
    ) -> None:
        """n periods of a smoothstep from q_from to q_to, then the settling time."""
        settle = math.ceil(_SETTLE_S / self.scene.control.dt_s)
        self.clock.start()
        for k in range(1, n + settle + 1):
            u = min(k / n, 1.0)
            s = u * u * (3.0 - 2.0 * u)  # smoothstep: starts and ends at rest
            q = tuple(q_from[j] + s * (q_to[j] - q_from[j]) for j in range(6))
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
        # the figures are the path's
        self.max_joint_diff_rad = self.max_tcp_diff_m = self.max_q7_diff_m = 0.0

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

    def robot_row(self) -> list[float]:
        """q1..q6 as the robot reports them [rad], the largest joint difference [rad] and
        the TCP distance [mm] to the twin, the board's q7 [m] and its distance from the
        twin's [mm] (NaN for a device that is absent)."""
        return self._row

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
        s = self.settings
        row = self._row
        if self.link is not None and self._robot_q is not None:
            diff = max(abs(a - b) for a, b in zip(self._robot_q, q_twin, strict=True))
            geom = self.scene.robot.geometry
            tcp = float(np.linalg.norm(fk(geom, self._robot_q).r - fk(geom, q_twin).r))
            self.max_joint_diff_rad = max(self.max_joint_diff_rad, diff)
            self.max_tcp_diff_m = max(self.max_tcp_diff_m, tcp)
            row[0:8] = [*self._robot_q, diff, tcp * 1000.0]
            if diff > s.stop_rad or tcp > s.stop_tcp_m:
                self._stop(
                    f"robot and twin diverge: joints {math.degrees(diff):.2f} deg apart, TCP "
                    f"{tcp * 1000:.1f} mm (stop at {math.degrees(s.stop_rad):.2f} deg, "
                    f"{s.stop_tcp_m * 1000:.0f} mm)"
                )
            elif warn and (diff > s.warn_rad or tcp > s.warn_tcp_m):
                self.warnings += 1
        q7_board = self.conveyor.q7_m() if self.conveyor is not None else None
        if q7_board is not None:
            d7 = abs(q7_board - q7_twin)
            self.max_q7_diff_m = max(self.max_q7_diff_m, d7)
            row[8:10] = [q7_board, d7 * 1000.0]
            if d7 > s.stop_q7_m:
                self._stop(
                    f"conveyor and twin diverge: q7 {d7 * 1000:.2f} mm apart "
                    f"(stop at {s.stop_q7_m * 1000:.1f} mm)"
                )
            elif warn and d7 > s.warn_q7_m:
                self.warnings += 1

    def report(self) -> dict[str, object]:
        """The lockstep's figures for summary.json."""
        out: dict[str, object] = {
            "stop_reason": self.stop_reason,
            "warning_periods": self.warnings,
            "late_cycles": len(self.clock.late),
            "missed_periods": self.clock.missed,
        }
        if self.link is not None:
            st = self.link.stats
            out["max_joint_diff_rad"] = round(self.max_joint_diff_rad, 6)
            out["max_tcp_diff_mm"] = round(self.max_tcp_diff_m * 1000.0, 4)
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
                "max_q7_diff_mm": round(self.max_q7_diff_m * 1000.0, 4),
                "lines_sent": cs.sent,
                "states": cs.states,
                "refused": cs.refused,
                "garbage": cs.garbage,
                "log": self.conveyor.log[-20:],
            }
        return out

    def close(self) -> None:
        gc.enable()
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
        if self.link is not None:
            if not self.link.ended:
                self.link.end()
            self.link.close()
        if self.emulator is not None:
            self.emulator.close()
        if self.conveyor is not None:
            self.conveyor.close()
        if self.conveyor_emulator is not None:
            self.conveyor_emulator.close()
        self.twin.close()
