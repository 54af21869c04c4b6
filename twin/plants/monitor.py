"""The divergence monitor: each period, the robot's joints against the twin's (largest
joint difference, and the distance of their TCPs by the same kinematics), and the
conveyor board's q7 against the twin's; past a warning threshold it counts, past a stop
threshold it names the reason the motion must end."""

from __future__ import annotations

import math

import numpy as np

from control.kinematics import ArmGeometry, fk
from twin.files.tables import DivergenceSettings

__all__ = ["DivergenceMonitor"]


class DivergenceMonitor:
    """Compares the devices with the twin and keeps the run's figures.

    Args:
        settings: The thresholds.
        geometry: The arm's kinematics (for the TCP distance).

    Attributes:
        warnings: Comparisons past a warning threshold.
        max_joint_diff_rad, max_tcp_diff_m, max_q7_diff_m: The largest differences.
        columns: The last comparison's CSV columns (``q1_robot_rad``.., ``div_rad``,
            ``div_tcp_mm``, ``q7_conveyor_m``, ``div_q7_mm``).
    """

    def __init__(self, settings: DivergenceSettings, geometry: ArmGeometry) -> None:
        self.settings = settings
        self.geometry = geometry
        self.warnings = 0
        self.warnings_by_kind: dict[str, int] = {}
        self.columns: dict[str, float] = {}
        self.reset_figures()

    def warn(self, kind: str) -> None:
        """Count a warning of ``kind`` (joints, tcp, q7, controller)."""
        self.warnings += 1
        self.warnings_by_kind[kind] = self.warnings_by_kind.get(kind, 0) + 1

    def reset_figures(self) -> None:
        """Forget the largest differences (the path's figures start after the move to
        its start)."""
        self.max_joint_diff_rad = self.max_tcp_diff_m = self.max_q7_diff_m = 0.0

    def compare(
        self,
        robot_q: list[float] | None,
        twin_q: list[float],
        board_q7_m: float | None,
        twin_q7_m: float,
        warn: bool = True,
    ) -> str | None:
        """One period's comparison (None for a device that is absent or did not report);
        returns why the motion must stop, or None. ``warn`` False: stop thresholds only."""
        s = self.settings
        cols = self.columns
        reason = None
        if robot_q is not None:
            diff = max(abs(a - b) for a, b in zip(robot_q, twin_q, strict=True))
            g = self.geometry
            tcp = float(np.linalg.norm(fk(g, robot_q).r - fk(g, twin_q).r))
            self.max_joint_diff_rad = max(self.max_joint_diff_rad, diff)
            self.max_tcp_diff_m = max(self.max_tcp_diff_m, tcp)
            for j, v in enumerate(robot_q, start=1):
                cols[f"q{j}_robot_rad"] = v
            cols["div_rad"], cols["div_tcp_mm"] = diff, tcp * 1000.0
            if diff > s.stop_rad or tcp > s.stop_tcp_m:
                reason = (
                    f"robot and twin diverge: joints {math.degrees(diff):.2f} deg apart, TCP "
                    f"{tcp * 1000:.1f} mm (stop at {math.degrees(s.stop_rad):.2f} deg, "
                    f"{s.stop_tcp_m * 1000:.0f} mm)"
                )
            elif warn and (diff > s.warn_rad or tcp > s.warn_tcp_m):
                self.warn("joints" if diff > s.warn_rad else "tcp")
        if board_q7_m is not None:
            d7 = abs(board_q7_m - twin_q7_m)
            self.max_q7_diff_m = max(self.max_q7_diff_m, d7)
            cols["q7_conveyor_m"], cols["div_q7_mm"] = board_q7_m, d7 * 1000.0
            if d7 > s.stop_q7_m:
                reason = reason or (
                    f"conveyor and twin diverge: q7 {d7 * 1000:.2f} mm apart "
                    f"(stop at {s.stop_q7_m * 1000:.1f} mm)"
                )
            elif warn and d7 > s.warn_q7_m:
                self.warn("q7")
        return reason
