"""The plant of a kinematic run: no dynamics, the joints are their references (shaped as
a robot's are, :func:`twin.plants.base.reference_shaper`) and q7 follows its reference
ramp exactly, so the measured q7 is the reference the cycle made
the period before (what the path design is checked with)."""

from __future__ import annotations

import math

import numpy as np

from control.kinematics import fk
from twin.files.scene import Scene
from twin.plants.base import reference_shaper

__all__ = ["KinematicPlant"]


class KinematicPlant:
    """:class:`twin.plants.base.Plant` whose joints follow their references exactly.

    Args:
        scene: The scene.
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.dynamic = False
        self.stop_reason: str | None = None
        self.ends_on: frozenset[str] = frozenset()
        self.wall_clock = False
        self.feedback_age_periods = 0
        self._q: tuple[float, ...] = (0.0,) * 6
        self._q7 = scene.q7_start_m
        self._part: int | None = None
        self._part_q7: float | None = None
        self._added = 0
        self.shaper = reference_shaper(scene)

    def start(self, q: tuple[float, ...], q7_m: float) -> None:
        self._q, self._q7 = tuple(q), q7_m
        if self.shaper is not None:
            self.shaper.reset(q)

    def measure(self) -> tuple[list[float], float]:
        return list(self._q), self._q7

    def actuate(self, q_ref: tuple[float, ...] | None, q7_ref_m: float, q7_vel_m_s: float) -> None:
        if q_ref is not None:
            self._q = tuple(q_ref if self.shaper is None else self.shaper.step(q_ref))
        # the period's ramp from the reference at its start, inside q7's range
        lim = self.scene.limits
        q7 = q7_ref_m + q7_vel_m_s * self.scene.control.dt_s
        self._q7 = min(max(q7, lim.lower[6]), lim.upper[6])

    def tcp_base(self) -> np.ndarray:
        return fk(self.scene.robot.geometry, self._q).r

    def spare_s(self) -> float:
        return math.inf  # (simulated time: nothing waits)

    def voltages(self) -> list[float]:
        return []

    def currents(self) -> list[float]:
        return []

    def show_part(self, index: int | None, q7_m: float | None = None) -> None:
        self._part, self._part_q7 = index, q7_m

    def add_part(self, mesh_file, rgba) -> int:
        self._added += 1  # nothing to show it in: only its index
        return len(self.scene.parts) + self._added - 1

    def finish(self, reason: str | None) -> None:
        pass  # nothing outside the process moves

    def feedback_tcp_base(self) -> None:
        return None

    def log_columns(self) -> dict[str, float]:
        return {}

    def close(self) -> None:
        pass
