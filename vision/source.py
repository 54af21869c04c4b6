"""Where camera frames come from: a real camera or a recording of one, through OpenCV's
``VideoCapture`` (V4L2 devices; video files and numbered image sequences, for replays).

A source is named as on the command line: ``device:N`` or ``device:/dev/videoN`` (a
camera, its width, height, frame rate and exposure set where the device takes them),
``file:VIDEO`` or ``file:PATTERN`` (``frames/img_%04d.png``). Every frame must be the
size the camera's calibration is for; a source that gives another is refused at its
first frame, naming both sizes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vision.contours import VisionError

__all__ = ["Frame", "VideoSource", "open_source"]


@dataclass(frozen=True)
class Frame:
    """One frame.

    Attributes:
        image: BGR, as OpenCV reads it.
        index: Its number from the source's start (0 first).
        time_s: When it was taken [s]: a recording's own clock (index over its frame
            rate), a device's the monotonic clock at the read.
    """

    image: np.ndarray
    index: int
    time_s: float


class VideoSource:
    """Frames from a camera or a recording (see the module).

    Args:
        target: A device number, a device's path, or a file or pattern.
        size_px: The frames' size (width, height) the calibration is for.
        live: A camera (its clock is the monotonic one; width, height, frame rate and
            exposure are asked of it); else a recording.
        fps: Frames per second: asked of a camera; a recording's clock when it does not
            say (None: what the source says, else 25).
        exposure: Asked of a camera (its driver's units; None: leave it).
    """

    def __init__(
        self,
        target: int | str,
        size_px: tuple[int, int],
        live: bool,
        fps: float | None = None,
        exposure: float | None = None,
    ) -> None:
        self.target, self.size_px, self.live = target, tuple(size_px), live
        backend = cv2.CAP_V4L2 if live else cv2.CAP_ANY
        self._cap = cv2.VideoCapture(target, backend)
        if not self._cap.isOpened():
            raise VisionError(f"cannot open the camera source {target!r}")
        if live:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, size_px[0])
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size_px[1])
            if fps is not None:
                self._cap.set(cv2.CAP_PROP_FPS, fps)
            if exposure is not None:
                self._cap.set(cv2.CAP_PROP_EXPOSURE, exposure)
        said = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps or (said if said and said > 0 else 25.0)
        self.index = 0

    def read(self) -> Frame | None:
        """The next frame (None at a recording's end, or when a camera stops giving)."""
        ok, image = self._cap.read()
        if not ok or image is None:
            return None
        h, w = image.shape[:2]
        if (w, h) != self.size_px:
            raise VisionError(
                f"the camera source {self.target!r} gives {w} x {h} frames; the camera's "
                f"calibration is for {self.size_px[0]} x {self.size_px[1]}"
            )
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        t = time.monotonic() if self.live else self.index / self.fps
        frame = Frame(image, self.index, t)
        self.index += 1
        return frame

    def close(self) -> None:
        self._cap.release()

    def __enter__(self) -> VideoSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_source(
    spec: str, size_px: tuple[int, int], fps: float | None = None, exposure: float | None = None
) -> VideoSource:
    """The source ``spec`` names (``device:N``, ``device:/dev/videoN``, ``file:PATH``)."""
    kind, _, rest = spec.partition(":")
    if kind == "device" and rest:
        target: int | str = int(rest) if rest.isdigit() else rest
        return VideoSource(target, size_px, live=True, fps=fps, exposure=exposure)
    if kind == "file" and rest:
        if "%" not in rest and not Path(rest).is_file():
            raise VisionError(f"camera source {spec!r}: no such file")
        return VideoSource(rest, size_px, live=False, fps=fps)
    raise VisionError(
        f"camera source {spec!r}: expected device:N, device:/dev/videoN or file:VIDEO_OR_PATTERN"
    )
