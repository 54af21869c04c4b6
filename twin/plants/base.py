"""What a run's physical side offers the case loop (:func:`twin.case.loop.run_case`): the
twin alone, the kinematic stand-in, or the real devices in lockstep with the twin all
implement :class:`Plant`, so the loop never asks what it has."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from control.shaping import JointShaper

if TYPE_CHECKING:
    from twin.files.scene import Scene

__all__ = ["LIMIT_MARGIN_RAD", "Plant", "reference_shaper"]

LIMIT_MARGIN_RAD = math.radians(0.5)
"""Commands stay this far inside the joint limits (a robot sent exactly to a limit that
is also its controller's range edge alarms on rounding)."""


def reference_shaper(scene: Scene, hardware: bool = False) -> JointShaper | None:
    """The shaping every plant puts the cycle's joint references through (the twin alone,
    the kinematic stand-in, the robot and twin in lockstep): the arm's joint limits and
    speeds, the acceleration of the scene's ``[lockstep] accel_time_s``. One reference
    for all, so the twin alone predicts what the robot is sent.

    A scene without ``[lockstep]`` is not a cell to run on hardware (the paper's own
    simulations, whose references the paper's model follows as they are): None, unless
    ``hardware`` (a lockstep plant, which always shapes, with the default settings)."""
    if scene.lockstep is None and not hardware:
        return None
    from twin.files.tables import DivergenceSettings

    robot = scene.robot
    settings = scene.lockstep or DivergenceSettings()
    return JointShaper(
        robot.q_min_rad,
        robot.q_max_rad,
        robot.qd_max_rad_s,
        settings.accel_time_s,
        scene.control.dt_s,
        margin_rad=LIMIT_MARGIN_RAD,
    )


class Plant(Protocol):
    """The physical side of a run.

    Attributes:
        dynamic: True when the plant has dynamics of its own (the actual TCP, voltages
            and currents are logged); False for the kinematic stand-in, whose joints
            are their references.
        stop_reason: None while the motion may go on; set (in words) when the plant
            ended it safely (a divergence, a lost link, a device's fault).
        ends_on: Kinds of event that end the motion on this plant besides the boundary
            (real hardware: ``joint_limit``, the robot must never be sent to hit one).
        wall_clock: The run keeps the wall clock's time (real devices): nothing may
            wait inside a period, so the camera's paths come when they are ready; False
            in simulated time (the loop waits for them: a run is the same on any
            machine).
        shaper: What the cycle's joint references are put through before they drive
            the joints (:func:`reference_shaper`; its counters are the case's figures).
        feedback_age_periods: How many periods before this one's measurement the instant
            is that :meth:`feedback_tcp_base` describes (the robot's reply to the last
            period's command reports the arm at that command's tick: 1); 0 without a
            robot.
    """

    dynamic: bool
    stop_reason: str | None
    ends_on: frozenset[str]
    wall_clock: bool
    shaper: JointShaper | None
    feedback_age_periods: int

    def start(self, q: tuple[float, ...], q7_m: float) -> None:
        """Bring the arm to q1..q6 [rad] and the axis to q7 [m], at rest."""

    def measure(self) -> tuple[list[float], float]:
        """The sensors now: actual q1..q6 [rad] and q7 [m]."""

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        """Drive towards the references for one control period (``q_ref`` None: hold
        where the references last were, an emergency stop)."""

    def spare_s(self) -> float:
        """Seconds this period still has for work that may wait a period (the path's
        upkeep, the camera's messages) with the rest of its own work done in time;
        ``math.inf`` in simulated time (nothing waits there: a run is the same on any
        machine)."""

    def tcp_base(self) -> Sequence[float]:
        """The actual TCP in the base frame [m], as last measured (x, y, z)."""

    def voltages(self) -> list[float]:
        """Drive voltages q1..q7 [V]."""

    def currents(self) -> list[float]:
        """Drive currents q1..q7 [A]."""

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        """Part ``index`` arrives in the cell, the axis at ``q7_m`` (None: no part)."""

    def add_part(self, mesh_file: Path, rgba: tuple[float, float, float, float]) -> int:
        """A part the camera saw (its mesh in the cell frame); returns the index
        :meth:`show_part` shows it by."""

    def finish(self, reason: str | None) -> None:
        """The run is over (``reason`` None: the path's end; else why it ended, an
        exception's included): bring the plant to rest within its limits and end its
        devices' motion."""

    def feedback_tcp_base(self) -> np.ndarray | None:
        """The TCP as the real robot's own feedback puts it, in the base frame [m] (FK of
        the joints it reported); None without a robot."""

    def log_columns(self) -> dict[str, float]:
        """This period's extra CSV columns by name (the devices' feedback in lockstep;
        empty for the twin alone); names from :data:`twin.runfolder.layout.CSV_COLUMNS`."""

    def close(self) -> None:
        """Release the plant (PyBullet, sockets, ports, emulators)."""
