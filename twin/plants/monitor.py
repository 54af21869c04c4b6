"""The divergence monitor: each period, the robot against the twin, and the conveyor
board's q7 against the twin's; past a warning threshold it counts, past a stop threshold
it names the reason the motion must end.

What it judges is what a stop needs, each side's lag known:

- The robot's feedback trails the twin. The controller's reply reports where the arm was
  when the command came (SPEC section 8), and its servo follows a period after: the
  feedback of one period is the arm the twin was ``feedback_lag_periods`` comparisons
  before. The robot is compared with the twin as it was then (a ring of the twin's
  states), not as it is now: a fast joint is then not "apart" by its own speed times the
  lag. What is left between two healthy sides is the two drives' difference and the
  sampling of two clocks, half a period of the twin's motion at most: that is each
  joint's allowance above the thresholds.
- Near the wrist's singular pose (|q5| under ``wrist_deg``) q4 and q6 turn fast and can
  counter-rotate about nearly one axis with the tool where it should be: there the tool's
  pose is judged (its TCP, and its orientation's angle from the twin's), not q4 and q6.
- A feedback that lags more than its nominal lag (replies that arrive periods late: the
  arm is not where the reply says any more) is found as the lag at which the twin's
  history matches the feedback best, while the joints move; ``stop_late_periods`` such
  periods in a row stop the motion.
- A joint whose feedback stays exactly the same while the twin's moves (a stuck encoder
  reading, a controller repeating itself) for ``stop_stuck_periods`` periods in a row
  stops the motion. The belt's likewise: the board's q7 unchanged while the twin's belt
  moves the q7 warning's distance (a jammed belt, a lost encoder) stops it.
- The board's clock is its own: over the last second of comparisons, how much less it
  went on than the periods did (its states' uptimes) is how far behind the PC's the
  board ran (an emulated board on a machine that did not run it). A q7 warning the
  twin's belt travel over that lag explains is counted as ``q7_board_behind``, not
  ``q7``: the board's belt was where the twin's was that long before. The stop's
  threshold is the same for both.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from control.kinematics import ArmGeometry, tool_frame
from twin.files.tables import DivergenceSettings

__all__ = ["DivergenceMonitor"]

_SEARCH = 16  # the lags the feedback is matched against, in periods beyond the nominal
_LAG_SHOWN_RAD = math.radians(0.03)  # the feedback this far from the nominal lag's twin
_STILL_RAD = 1e-5  # a twin joint moving more than this in a period: a frozen reading shows
_BOARD_WINDOW = 150  # the comparisons over which the board's clock is judged (1 s or so)


class DivergenceMonitor:
    """Compares the devices with the twin and keeps the run's figures.

    Args:
        settings: The thresholds.
        geometry: The arm's kinematics (for the TCP distance and the tool's orientation).

    Attributes:
        warnings: Comparisons past a warning threshold.
        max_joint_diff_rad, max_tcp_diff_m, max_q7_diff_m, max_rot_diff_rad: The
            largest differences (the joints': those judged, against the twin as it was
            at the feedback's lag).
        max_board_behind_periods: The most the board's clock fell behind the periods'
            within a second of comparisons [periods].
        columns: The last comparison's CSV columns (``q1_robot_rad``.., ``div_rad``,
            ``div_tcp_mm``, ``div_rot_deg``, ``q7_conveyor_m``, ``div_q7_mm``).
    """

    def __init__(self, settings: DivergenceSettings, geometry: ArmGeometry) -> None:
        self.settings = settings
        self.geometry = geometry
        self.warnings = 0
        self.warnings_by_kind: dict[str, int] = {}
        self.columns: dict[str, float] = {}
        self.lag = settings.feedback_lag_periods
        # the twin's states, newest last: (q, TCP, rotation matrix)
        self._twin: deque[tuple[list[float], np.ndarray, np.ndarray]] = deque(
            maxlen=self.lag + _SEARCH + 2
        )
        self._wrist = math.sin(math.radians(settings.wrist_deg))
        self._late_in_row = 0
        self._still_in_row = [0] * 6
        self._robot_last: list[float] | None = None
        self._board_last: float | None = None  # the board's q7 at its last change
        self._moved_since_count = 0.0  # the twin's belt since then, in the board's time [m]
        # the board's clock over the last comparisons (periods of it each), and the
        # twin's q7 at each
        self._shares: deque[float] = deque(maxlen=_BOARD_WINDOW)
        self._share_sum = 0.0
        self._twin7: deque[float] = deque(maxlen=_BOARD_WINDOW + 1)
        self.reset_figures()

    def warn(self, kind: str) -> None:
        """Count a warning of ``kind`` (joints, tcp, orientation, q7, q7_board_behind,
        controller)."""
        self.warnings += 1
        self.warnings_by_kind[kind] = self.warnings_by_kind.get(kind, 0) + 1

    def reset_figures(self) -> None:
        """Forget the largest differences (the path's figures start after the move to
        its start)."""
        self.max_joint_diff_rad = self.max_tcp_diff_m = self.max_q7_diff_m = 0.0
        self.max_rot_diff_rad = 0.0
        self.max_lag_periods = self.lag
        self.max_board_behind_periods = 0.0

    def _pose(self, q: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """The TCP and the tool's frame (rows a, b, a x b)."""
        f = tool_frame(self.geometry.ik_array, np.asarray(q, dtype=float))
        return f[0], f[1:]

    def compare(
        self,
        robot_q: list[float] | None,
        twin_q: list[float],
        board_q7_m: float | None,
        twin_q7_m: float,
        warn: bool = True,
        board_share: float = 1.0,
    ) -> str | None:
        """One period's comparison (None for a device that is absent or did not report;
        the twin's state is kept each period all the same); returns why the motion must
        stop, or None. ``warn`` False: stop thresholds only. ``board_share``: how much of
        a period the board's own clock went on since its last state (1: a new state a
        period on; 0: none came; less where the board runs slow, an emulated one on a
        loaded machine; more after periods without one)."""
        reason = None
        self._twin.append((list(twin_q), *self._pose(twin_q)))
        if robot_q is not None:
            reason = self._robot(robot_q, warn)
        if board_q7_m is not None:
            reason = (
                self._board(board_q7_m, twin_q7_m, warn, board_share) if reason is None else reason
            )
        return reason

    def _robot(self, robot_q: list[float], warn: bool) -> str | None:
        s, cols, hist = self.settings, self.columns, self._twin
        back = min(self.lag, len(hist) - 1)
        q_then, r_then, R_then = hist[-1 - back]
        q_before, r_before, R_before = hist[-2 - back] if len(hist) > back + 1 else hist[-1 - back]
        r_robot, R_robot = self._pose(robot_q)
        near_wrist = abs(math.sin(q_then[4])) < self._wrist
        # the joints judged (q4, q6 aside near the wrist's singular pose), each with half
        # a period of the twin's own motion allowed for the two clocks
        excess_warn = excess_stop = -math.inf
        worst, worst_j = 0.0, 0
        for j in range(6):
            if near_wrist and j in (3, 5):
                continue
            d = abs(robot_q[j] - q_then[j])
            slack = 0.5 * abs(q_then[j] - q_before[j])
            excess_warn = max(excess_warn, d - slack - s.warn_rad)
            excess_stop = max(excess_stop, d - slack - s.stop_rad)
            if d > worst:
                worst, worst_j = d, j
        tcp = math.dist(r_robot, r_then)
        tcp_slack = 0.5 * math.dist(r_then, r_before)
        rot = _angle(R_robot, R_then)
        rot_slack = 0.5 * _angle(R_then, R_before)
        self.max_joint_diff_rad = max(self.max_joint_diff_rad, worst)
        self.max_tcp_diff_m = max(self.max_tcp_diff_m, tcp)
        self.max_rot_diff_rad = max(self.max_rot_diff_rad, rot)
        for j, v in enumerate(robot_q, start=1):
            cols[f"q{j}_robot_rad"] = v
        cols["div_rad"], cols["div_tcp_mm"] = worst, tcp * 1000.0
        cols["div_rot_deg"] = math.degrees(rot)
        lagging = f"the twin {self.lag} period(s) before, the feedback's lag"
        if excess_stop > 0.0:
            return (
                f"robot and twin diverge: q{worst_j + 1} {math.degrees(worst):.2f} deg apart "
                f"from {lagging} (stop at {math.degrees(s.stop_rad):.2f} deg)"
            )
        if tcp - tcp_slack > s.stop_tcp_m:
            return (
                f"robot and twin diverge: TCP {tcp * 1000:.1f} mm apart from {lagging} "
                f"(stop at {s.stop_tcp_m * 1000:.0f} mm)"
            )
        if rot - rot_slack > s.stop_rad:
            return (
                f"robot and twin diverge: the tool turned {math.degrees(rot):.2f} deg from "
                f"{lagging} (stop at {math.degrees(s.stop_rad):.2f} deg)"
            )
        reason = self._stuck(robot_q) or self._late(robot_q)
        if reason is None and warn:
            if excess_warn > 0.0:
                self.warn("joints")
            elif tcp - tcp_slack > s.warn_tcp_m:
                self.warn("tcp")
            elif rot - rot_slack > s.warn_rad:
                self.warn("orientation")
        return reason

    def _stuck(self, robot_q: list[float]) -> str | None:
        """A joint's reading that does not change while the twin's joint moves."""
        last, self._robot_last = self._robot_last, list(robot_q)
        hist = self._twin
        if last is None or len(hist) < 2:
            return None
        moved = [abs(a - b) for a, b in zip(hist[-1][0], hist[-2][0], strict=True)]
        for j in range(6):
            if robot_q[j] == last[j] and moved[j] > _STILL_RAD:
                self._still_in_row[j] += 1
            else:
                self._still_in_row[j] = 0
            if self._still_in_row[j] >= self.settings.stop_stuck_periods:
                return (
                    f"the robot's feedback of q{j + 1} has not changed for "
                    f"{self._still_in_row[j]} periods while the twin's moved "
                    f"(stop at {self.settings.stop_stuck_periods})"
                )
        return None

    def _late(self, robot_q: list[float]) -> str | None:
        """The feedback's lag, where the joints move enough to show it: the twin's state it
        matches best; later than nominal in ``stop_late_periods`` periods in a row stops."""
        hist = self._twin
        n = len(hist)
        if n < self.lag + 3:
            return None
        # each state's largest joint difference, newest first
        dists = np.abs(np.array([h[0] for h in reversed(hist)]) - robot_q).max(axis=1)
        best_lag = int(np.argmin(dists))
        # the joints moved enough between the two lags to tell them apart: the feedback
        # far from the nominal lag's twin, and much nearer an older one
        nominal = float(dists[self.lag])
        if nominal < _LAG_SHOWN_RAD or dists[best_lag] > 0.5 * nominal:
            best_lag = self.lag
        self.max_lag_periods = max(self.max_lag_periods, best_lag)
        self._late_in_row = self._late_in_row + 1 if best_lag >= self.lag + 2 else 0
        if self._late_in_row >= self.settings.stop_late_periods:
            return (
                f"the robot's feedback is {best_lag} periods old (nominal {self.lag}) in "
                f"{self._late_in_row} periods in a row: its replies come late, the arm is "
                "not where they say"
            )
        return None

    def _board(self, board_q7_m: float, twin_q7_m: float, warn: bool, share: float) -> str | None:
        s, cols = self.settings, self.columns
        behind = self._board_behind(share, twin_q7_m)
        d7 = abs(board_q7_m - twin_q7_m)
        self.max_q7_diff_m = max(self.max_q7_diff_m, d7)
        cols["q7_conveyor_m"], cols["div_q7_mm"] = board_q7_m, d7 * 1000.0
        if d7 > s.stop_q7_m:
            return (
                f"conveyor and twin diverge: q7 {d7 * 1000:.2f} mm apart "
                f"(stop at {s.stop_q7_m * 1000:.1f} mm)"
            )
        # the board's count frozen while the twin's belt went stop_frozen_q7_m (a jammed
        # belt, a cut encoder: the board's own stall check takes half a second), the belt
        # counted in the board's own time: a count that is old because its line is late
        # (a stalled port, the machine) or because the board's clock ran slow is not a
        # frozen one; nor is one of a board catching up after its clock fell behind (its
        # stretch of time is the twin's of that long before); nor one of a belt that
        # stands ahead of the twin's (it is where the reference is: a board that caught
        # up after a pause waits for it)
        if board_q7_m != self._board_last:
            self._board_last, self._moved_since_count = board_q7_m, 0.0
        elif share > 0.0:
            self._moved_since_count += self._twin_at(behind) - self._twin_at(behind + share)
            trailing = (twin_q7_m - board_q7_m) * self._moved_since_count > 0.0
            if trailing and abs(self._moved_since_count) > s.stop_frozen_q7_m:
                return (
                    f"the conveyor's q7 has not changed while the twin's belt moved "
                    f"{abs(self._moved_since_count) * 1000:.2f} mm (stop at "
                    f"{s.stop_frozen_q7_m * 1000:.1f} mm): a jammed belt or a lost encoder"
                )
        if warn and d7 > s.warn_q7_m:
            # (the twin's belt travel over the board's lag: where its belt was then)
            lagged = abs(twin_q7_m - self._twin_at(math.ceil(behind)))
            self.warn("q7_board_behind" if d7 - lagged <= s.warn_q7_m else "q7")
        return None

    def _twin_at(self, periods: float) -> float:
        """The twin's q7 ``periods`` comparisons ago (between two, on the line between
        them; before the oldest kept, the oldest)."""
        h = self._twin7
        k = min(int(periods), len(h) - 1)
        if k + 1 >= len(h):
            return h[0]
        f = min(periods - k, 1.0)
        return h[-1 - k] + f * (h[-2 - k] - h[-1 - k])

    def _board_behind(self, share: float, twin_q7_m: float) -> float:
        """How many periods less the board's clock went on than the last comparisons
        (at most ``_BOARD_WINDOW``) did, at least 0; the twin's q7 kept beside."""
        if len(self._shares) == self._shares.maxlen:
            self._share_sum -= self._shares[0]
        self._shares.append(share)
        self._share_sum += share
        self._twin7.append(twin_q7_m)
        behind = max(0.0, len(self._shares) - self._share_sum)
        self.max_board_behind_periods = max(self.max_board_behind_periods, behind)
        return behind


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """The angle of the rotation between two frames [rad]."""
    c = 0.5 * (float(np.vdot(Ra, Rb)) - 1.0)  # (trace(Ra^T Rb) - 1) / 2
    return math.acos(min(1.0, max(-1.0, c)))
