"""Parts that arrive by themselves: nobody tells the program when a part is under the
camera; the frames do.

A part counts as arrived when one complete part (not cut by the image's border) is in
view and its contour is still: its centroid moved less than ``still_px`` and its area
changed by less than ``still_area`` (a fraction) over ``still_frames`` frames in a row.
It arrives once: it must leave the view (a frame with no part) before another can. The
rest are events with names: ``two_parts`` (more than one part in view: none is taken),
``left_unworked`` (a part that was in view whole and left without ever keeping still).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vision.contours import ContourSettings, NoPartError, PartCutError, find_part_contours
from vision.source import Frame

__all__ = ["ArrivalDetector", "ArrivalSettings", "SceneEvent"]


@dataclass(frozen=True)
class ArrivalSettings:
    """When a part in view counts as arrived (``[vision]``'s ``arrive_*`` keys)."""

    still_frames: int = 5
    still_px: float = 1.0
    still_area: float = 0.01


@dataclass(frozen=True)
class SceneEvent:
    """What the frames showed.

    Attributes:
        kind: ``arrived``, ``two_parts`` or ``left_unworked``.
        frame: The frame it was seen in (``arrived``: the one to plan from).
        contour_px: The part's contour in that frame (``arrived`` only).
        centroid_px: Its centroid (x, y) [px] (None for ``two_parts``).
    """

    kind: str
    frame: Frame
    contour_px: np.ndarray | None = None
    centroid_px: tuple[float, float] | None = None


def _centroid_area(contour: np.ndarray) -> tuple[np.ndarray, float]:
    m = cv2.moments(contour.astype(np.float32))
    if m["m00"] <= 0:
        return contour.mean(axis=0), 0.0
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]]), float(m["m00"])


class ArrivalDetector:
    """Watches the frames and says when a part has arrived (see the module).

    Args:
        settings: When a part counts as still.
        contours: How parts are found in a frame.
    """

    def __init__(
        self, settings: ArrivalSettings | None = None, contours: ContourSettings | None = None
    ) -> None:
        self.settings = settings or ArrivalSettings()
        self.contours = contours
        self._still = 0
        self._last: tuple[np.ndarray, float] | None = None
        self._episode = False  # a part has been in view since the view was last empty
        self._arrived = False  # ... and it arrived
        self._whole = False  # ... and it was in view whole at some frame
        self._two = False  # two_parts said for this episode

    def update(self, frame: Frame) -> list[SceneEvent]:
        """This frame's events (most frames: none)."""
        try:
            found = find_part_contours(frame.image, self.contours)
        except NoPartError:
            return self._empty(frame)
        except PartCutError:  # coming in or going out
            self._episode, self._still, self._last = True, 0, None
            return []
        self._episode = True
        if len(found) > 1:
            self._still, self._last = 0, None
            if not self._two:
                self._two = True
                return [SceneEvent("two_parts", frame)]
            return []
        contour = found[0]
        centroid, area = _centroid_area(contour)
        self._whole = True
        s = self.settings
        if self._last is not None:
            moved = float(np.linalg.norm(centroid - self._last[0]))
            grew = abs(area - self._last[1]) / max(self._last[1], 1.0)
            self._still = self._still + 1 if moved < s.still_px and grew < s.still_area else 0
        self._last = (centroid, area)
        if self._still + 1 >= s.still_frames and not self._arrived:
            self._arrived = True
            return [SceneEvent("arrived", frame, contour, (float(centroid[0]), float(centroid[1])))]
        return []

    def _empty(self, frame: Frame) -> list[SceneEvent]:
        events = []
        if self._episode and self._whole and not self._arrived:
            events.append(SceneEvent("left_unworked", frame))
        self._episode = self._arrived = self._whole = self._two = False
        self._still, self._last = 0, None
        return events
