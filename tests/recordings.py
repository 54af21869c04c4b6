"""Recordings made by the twin's camera, for the tests that replay them as a real
camera's: written with cv2.VideoWriter (MJPG, lossy like a real camera's) and read back
through VideoCapture."""

from __future__ import annotations

from pathlib import Path

import cv2

from twin.sim.cell import Cell

Q_AWAY = (-2.5, -1.2, 1.0, 0.0, 0.5, 0.0)  # the arm turned away, out of the view


def record_belt(scene, video: Path, frames: list[tuple[int | None, float]], fps: float) -> Path:
    """One frame per ``(part, q7)``: the scene's part ``part`` (None: none) ridden by the
    belt to ``q7`` from its place at q7 = 0, the arm out of the view."""
    cam = scene.camera
    writer = cv2.VideoWriter(
        str(video), cv2.VideoWriter_fourcc(*"MJPG"), fps, (cam.width_px, cam.height_px)
    )
    assert writer.isOpened()
    with Cell(scene, scene.twin) as cell:
        for part, q7 in frames:
            cell.show_part(part, 0.0)
            cell.reset(Q_AWAY, q7)
            writer.write(cell.render()[:, :, ::-1].copy())
    writer.release()
    return video


def arriving(part: int, empty: int, moving: int, step_m: float, rest: int):
    """Frames of ``part`` brought in by the belt: ``empty`` frames with no part, then
    ``moving`` frames coming in ``step_m`` apart, then ``rest`` frames at its place."""
    frames: list[tuple[int | None, float]] = [(None, 0.0)] * empty
    frames += [(part, -step_m * (moving - k)) for k in range(moving)]
    return frames + [(part, 0.0)] * rest
