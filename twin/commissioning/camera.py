"""The camera checked: its frames read as a run reads them, their size against the
camera's calibration (a source of another size is refused, naming both), a live camera's
frame rate measured against what the scene asks, the calibration's presence, and one
frame saved to look at."""

from __future__ import annotations

import time
from pathlib import Path

import cv2

from control.errors import TwincellError
from twin.commissioning.verdicts import Verdict, failed, passed
from twin.files.scene import Scene

__all__ = ["FRAMES", "check_camera"]

FRAMES = 30
"""Frames read (a live camera's rate is measured over them)."""


def check_camera(scene: Scene, source: str, folder: Path) -> list[Verdict]:
    """The verdicts on the camera ``source`` (``device:N``, ``file:...``); the first frame
    saved as ``folder/check_frame.png``."""
    from vision.source import open_source

    cam = scene.camera
    if cam is None or scene.vision is None:
        return [
            failed(
                "camera: scene",
                f"{scene.path.name} has no [camera] and [vision]",
                "a scene with a real camera needs both (docs/vision.md)",
            )
        ]
    size = (cam.width_px, cam.height_px)
    out = [
        passed("camera: calibration", f"{size[0]} x {size[1]} px, calibrated")
        if cam.K is not None
        else Verdict(
            "camera: calibration",
            "warn",
            f"{size[0]} x {size[1]} px, no calibration: the view's nominal pinhole",
            "calibrate it: twincell calibrate (docs/vision.md)",
        )
    ]
    try:
        src = open_source(source, size, cam.fps, cam.exposure)
    except TwincellError as e:
        return out + [
            failed("camera: source", str(e), "check the device (v4l2-ctl --list-devices)")
        ]
    try:
        first, n, t0 = None, 0, time.monotonic()
        try:
            while n < FRAMES:
                frame = src.read()
                if frame is None:
                    break
                first = first if first is not None else frame
                n += 1
        except TwincellError as e:
            return out + [
                failed("camera: frames", str(e), "set the camera to its calibration's size")
            ]
        seconds = time.monotonic() - t0
    finally:
        src.close()
    if first is None:
        return out + [
            failed("camera: frames", "no frame came", "check the camera's cable and power")
        ]
    folder.mkdir(parents=True, exist_ok=True)
    saved = folder / "check_frame.png"
    cv2.imwrite(str(saved), first.image)
    h, w = first.image.shape[:2]
    out.append(
        passed(
            "camera: frames",
            f"{n} frame{'s' if n > 1 else ''} of {w} x {h} px; the first in {saved}",
        )
    )
    if src.live and n > 1:
        rate = (n - 1) / max(seconds, 1e-6)
        asked = cam.fps
        found = f"{rate:.1f} frames a second" + (f" (the scene asks {asked:g})" if asked else "")
        if asked and rate < 0.8 * asked:
            out.append(
                Verdict(
                    "camera: rate",
                    "warn",
                    found,
                    "a longer exposure or a USB hub slows it: check exposure and the port",
                )
            )
        else:
            out.append(passed("camera: rate", found))
    return out
