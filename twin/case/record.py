"""A period's record: the deviation D of the actual tool from the reference (and the
robot's own feedback's, and against the part's true edge on a contour) into the case's
result, and the period's row into the run log."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

from control.period import P_Q, P_Q7, P_R, P_S
from twin.case.result import CaseResult
from twin.plants.base import Plant
from twin.runfolder.cells import EMPTY
from twin.runfolder.layout import CSV_GROUPS, CaseLog

__all__ = ["PeriodRecorder"]


class PeriodRecorder:
    """Records each period of a case on ``plant`` into ``result`` and ``log`` (None: no
    log), the tool's points taken into the path frame of ``axis`` (the scene's)."""

    def __init__(
        self,
        result: CaseResult,
        plant: Plant,
        log: CaseLog | None,
        axis,
        recording=None,
        part: Callable[[], tuple[int, float] | None] | None = None,
    ) -> None:
        self.result, self.plant, self.log = result, plant, log
        self.to_path = _path_frame(axis)
        self.recording = recording  # (twin.recording.CaseRecording, or None)
        self.part = part  # the scene's part in the cell: (index, q7 when it came), or None
        self.k = 0  # the period's number
        # the reference and q7 of the last periods, the oldest first: the robot's feedback
        # is judged against those of the instant it describes (the part moved since)
        self._then: deque[tuple[Sequence[float], float]] = deque(
            maxlen=plant.feedback_age_periods + 1
        )

    def record(self, cells: list[float], q_act: list[float]) -> None:
        """The period's deviation and its row (``cells``: the period's first cells,
        :attr:`control.period.ControlPeriod.per`'s; ``q_act``: the measured q1..q6)."""
        s_m, r_ref, q7_m = cells[P_S], cells[P_R : P_R + 3], cells[P_Q7]
        on_contour = self.result.contour_at(s_m)
        accuracy = on_contour[9] if on_contour is not None else None
        plant = self.plant
        D_part = EMPTY
        if plant.dynamic:
            tcp = self.to_path(plant.tcp_base(), q7_m)
            D_mm = 1000.0 * math.dist(tcp, r_ref)
            self.result.add_deviation(D_mm, on_contour)
            if accuracy is not None:
                D_part = accuracy.add(tcp, r_ref)
                if D_part is None:
                    D_part = EMPTY
            actual = [*tcp, D_mm, *q_act, *plant.voltages(), *plant.currents()]
        else:  # the actual is the reference
            actual = [*r_ref, 0.0, *cells[P_Q : P_Q + 6], *_EMPTY14]
            if accuracy is not None:
                accuracy.add(None, r_ref)
        devices = plant.log_columns()
        fb = plant.feedback_tcp_base()
        D_robot = EMPTY
        then = self._then
        then.append((r_ref, q7_m))
        if fb is not None:  # the tool where the robot's own feedback puts it, then
            r_then, q7_then = then[0]
            fb_path = self.to_path(fb, q7_then)
            D_robot = 1000.0 * math.dist(fb_path, r_then)
            self.result.add_robot_deviation(D_robot, on_contour)
            if accuracy is not None:
                accuracy.add_robot(fb_path)
        k = self.k
        self.k = k + 1
        rec = self.recording
        if rec is not None and k % rec.every:
            rec = None
        if self.log is None and rec is None:
            return
        part = 0 if on_contour is None else on_contour[0] + 1
        if devices:
            extra = [devices.get(c, EMPTY) for c in _DEVICE_COLUMNS]
            extra.append(part)
            extra.append(D_robot)
            extra += [devices.get(c, EMPTY) for c in ("robot_ccount", "robot_tcount")]
        else:
            extra = [*_NO_DEVICES, part, D_robot, EMPTY, EMPTY]
        row = [*cells, *actual, *extra, D_part, self.result.q7.reversals]
        if self.log is not None:
            self.log.cells(row)
        if rec is not None:
            rec.period(k, cells[0], row, self.part() if self.part is not None else None)


_EMPTY14 = [EMPTY] * 14
_DEVICE_COLUMNS = dict(CSV_GROUPS)["devices"]
_NO_DEVICES = [EMPTY] * len(_DEVICE_COLUMNS)


def _path_frame(axis) -> Callable[[Sequence[float], float], tuple[float, float, float]]:
    """``axis.to_path`` of one point, in plain floats (a few times quicker than numpy's
    for three numbers, once a period)."""
    rows = (tuple(map(float, row)) for row in axis.R_base_path)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
    p0, p1, p2 = map(float, axis.p_base_path_m)
    c0, c1, c2 = (axis.sign * float(v) for v in axis.direction)

    def to_path(r_base: Sequence[float], q7_m: float) -> tuple[float, float, float]:
        x, y, z = r_base
        d0, d1, d2 = x - p0 - q7_m * c0, y - p1 - q7_m * c1, z - p2 - q7_m * c2
        return (
            r00 * d0 + r10 * d1 + r20 * d2,
            r01 * d0 + r11 * d1 + r21 * d2,
            r02 * d0 + r12 * d1 + r22 * d2,
        )

    return to_path
