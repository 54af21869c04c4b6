"""Lockstep: the real robot (or its emulator) and the twin driven by the same references,
period by period, with a divergence monitor that ends the motion safely.

Each controller period (7.1 ms): the control cycle's references go to the robot (in the
controller's joints, through the robot description's joint map) and to the twin; the
robot's feedback and the twin's state come back and are compared joint by joint and at
the TCP. The loop holds its period on the monotonic clock. Until the conveyor's hardware
exists, q7 is the twin's conveyor (its sensor feeds the cycle).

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
from hardware.melfa import LinkLostError, MelfaLink
from hardware.melfa_emulator import MelfaEmulator
from twin.dynamic import TwinPlant
from twin.scene import Scene
from twin.scene_twin import DivergenceSettings

__all__ = ["DivergenceSettings", "LockstepPlant", "StartError", "emulator_for"]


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


_SETTLE_S = 0.5  # held at the path's start before the path begins [s]


class StartError(TwincellError):
    """The robot cannot be brought to the path's start safely."""


class LockstepPlant:
    """The robot and the twin as one plant of :func:`twin.kinematic.run_case`.

    The cycle's measurements (arm and q7) are the twin's; the robot follows the same
    references and is watched. ``stop_reason`` is set (and the motion held) when the
    robot diverges from the twin past a stop threshold or the link is lost.
    """

    def __init__(
        self,
        scene: Scene,
        link: MelfaLink,
        settings: DivergenceSettings | None = None,
        emulator: MelfaEmulator | None = None,
    ):
        if scene.robot.joint_map is None:
            raise TwincellError(f"{scene.robot.path}: no [controller] joint map for a real robot")
        self.scene = scene
        self.link = link
        self.emulator = emulator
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
        self._row = [math.nan] * 8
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
        settle = math.ceil(_SETTLE_S / self.scene.control.dt_s)
        self.clock.start()
        for k in range(1, n + settle + 1):
            u = min(k / n, 1.0)
            s = u * u * (3.0 - 2.0 * u)  # smoothstep: starts and ends at rest
            q = tuple(q_now[j] + s * (q_start[j] - q_now[j]) for j in range(6))
            q_twin, _ = self.twin.measure()  # now, when the robot's reply is read too
            self._send(q)
            self.twin.actuate(q, q7_m, 0.0)
            # The servo's lag shows while the joints move fast: only stop thresholds here.
            self._compare(q_twin, warn=False)
            self.clock.wait()
            if self.stop_reason:
                raise StartError(f"while bringing the robot to the start: {self.stop_reason}")
        self.max_joint_diff_rad = self.max_tcp_diff_m = 0.0  # the figures are the path's

    def measure(self) -> tuple[list[float], float]:
        return self.twin.measure()

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        # The twin as measured at this period's start, the robot as its reply to this
        # period's command reports it: the same instant, give or take the link.
        q_twin = self.twin.last_q()
        if self.stop_reason is None:
            self._send(q_ref if q_ref is not None else tuple(self.map.to_model(self._last_J)))
        self.twin.actuate(q_ref, q7_ref_m, q7_vel_m_s)
        self._compare(q_twin)
        self.clock.wait()

    def tcp_base(self) -> np.ndarray:
        return self.twin.tcp_base()

    def voltages(self) -> list[float]:
        return self.twin.voltages()

    def currents(self) -> list[float]:
        return self.twin.currents()

    def robot_row(self) -> list[float]:
        """q1..q6 as the robot reports them [rad], the largest joint difference [rad] and
        the TCP distance [mm] to the twin."""
        return self._row

    def render(self) -> np.ndarray:
        return self.twin.render()

    # --- the robot -------------------------------------------------------------------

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

    def _stop(self, reason: str) -> None:
        if self.stop_reason is None:
            self.stop_reason = reason
            if not self.link.ended:
                for _ in range(3):  # hold where it is for a few periods, then end
                    try:
                        self.link.move(self._last_J)
                    except LinkLostError:
                        break
                self.link.end()

    def _compare(self, q_twin: list[float], warn: bool = True) -> None:
        if self._robot_q is None:
            return
        diff = max(abs(a - b) for a, b in zip(self._robot_q, q_twin, strict=True))
        geom = self.scene.robot.geometry
        tcp = float(np.linalg.norm(fk(geom, self._robot_q).r - fk(geom, q_twin).r))
        self.max_joint_diff_rad = max(self.max_joint_diff_rad, diff)
        self.max_tcp_diff_m = max(self.max_tcp_diff_m, tcp)
        self._row = [*self._robot_q, diff, tcp * 1000.0]
        s = self.settings
        if diff > s.stop_rad or tcp > s.stop_tcp_m:
            self._stop(
                f"robot and twin diverge: joints {math.degrees(diff):.2f} deg apart, TCP "
                f"{tcp * 1000:.1f} mm (stop at {math.degrees(s.stop_rad):.2f} deg, "
                f"{s.stop_tcp_m * 1000:.0f} mm)"
            )
        elif warn and (diff > s.warn_rad or tcp > s.warn_tcp_m):
            self.warnings += 1

    def report(self) -> dict[str, object]:
        """The lockstep's figures for summary.json."""
        st = self.link.stats
        return {
            "stop_reason": self.stop_reason,
            "max_joint_diff_rad": round(self.max_joint_diff_rad, 6),
            "max_tcp_diff_mm": round(self.max_tcp_diff_m * 1000.0, 4),
            "warning_periods": self.warnings,
            "late_cycles": len(self.clock.late),
            "missed_periods": self.clock.missed,
            "packets": {
                "sent": st.sent,
                "received": st.received,
                "lost": st.lost,
                "late": st.late,
                "foreign": st.foreign,
                "garbage": st.garbage,
            },
        }

    def close(self) -> None:
        gc.enable()
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
        if not self.link.ended:
            self.link.end()
        self.link.close()
        if self.emulator is not None:
            self.emulator.close()
        self.twin.close()
