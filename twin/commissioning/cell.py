"""The whole cell checked before it moves: this machine, then each device asked for (a
device not asked for is a skip, not a pass)."""

from __future__ import annotations

from pathlib import Path

from twin.commissioning.camera import check_camera
from twin.commissioning.conveyor import check_conveyor
from twin.commissioning.machine import check_machine
from twin.commissioning.robot import check_robot
from twin.commissioning.verdicts import Verdict
from twin.files.scene import Scene

__all__ = ["check_cell"]


def check_cell(
    scene: Scene,
    robot: str | None = None,
    conveyor: str | None = None,
    camera: str | None = None,
    folder: Path = Path("runs"),
    machine: bool = True,
) -> list[Verdict]:
    """The verdicts, one a line: this machine (unless ``machine`` is False), the robot,
    the conveyor and the camera at the URIs given (None: skipped); a camera's frame is
    saved in ``folder``."""
    out = check_machine(scene.control.dt_s) if machine else []
    if robot is None:
        out.append(Verdict("robot", "skip", "not asked (--robot URI)"))
    else:
        out += check_robot(scene, robot)
    if conveyor is None:
        out.append(Verdict("conveyor", "skip", "not asked (--conveyor URI)"))
    else:
        out += check_conveyor(scene, conveyor)
    if camera is None:
        out.append(Verdict("camera", "skip", "not asked (--camera SOURCE)"))
    else:
        out += check_camera(scene, camera, folder)
    return out
