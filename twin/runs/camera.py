"""The camera in the loop: the parts arrive in the cell one after another, and at each
one's capture time the cell's camera takes an image of it, the vision pipeline turns it
into a tool path, and the program device gets that path then, not before (trajectories
unknown in advance)."""

from __future__ import annotations

import bisect
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from control.errors import TwincellError
from control.path import Waypoints
from twin.files.scene import Scene
from twin.plants.base import Plant
from vision.plan import plan_image, write_overlay
from vision.toolpath import ToolPathSettings

__all__ = ["Capture", "CaptureResult", "PartsInTheLoop"]


@dataclass(frozen=True)
class CaptureResult:
    """What one capture gave.

    Attributes:
        time_s: When the image was taken [s].
        q7_m: The axis position then [m].
        contour_points: Points of the part's contour found.
        segments: The tool path in the path frame, for the program device.
        image: Where the image was saved (None when not saved).
        part_index: Which of the scene's parts (0: the first).
        part_name: Its name.
        q7_arrive_m: The axis position when the part arrived [m].
    """

    time_s: float
    q7_m: float
    contour_points: int
    segments: list[Waypoints]
    image: Path | None
    part_index: int = 0
    part_name: str = ""
    q7_arrive_m: float = 0.0

    def summary(self) -> dict[str, object]:
        return {
            "part": self.part_index + 1,
            "part_name": self.part_name,
            "q7_arrive_m": round(self.q7_arrive_m, 6),
            "time_s": round(self.time_s, 6),
            "q7_m": round(self.q7_m, 6),
            "contour_points": self.contour_points,
            "spline_pieces": len(self.segments[1].r) - 1,
            "image": self.image.name if self.image else None,
        }


class Capture:
    """Takes the scene's picture and plans its path.

    Args:
        scene: A scene with ``[vision]``, ``[camera]`` and ``[part]``.
        index: Which of the scene's parts (0: the first); it is photographed
            ``[vision] capture_s`` after its arrival.
    """

    def __init__(self, scene: Scene, index: int = 0) -> None:
        if scene.vision is None or scene.camera is None or not scene.parts:
            raise TwincellError(
                f"{scene.path}: a camera-made path needs [vision], [camera], [part]"
            )
        v = scene.vision
        placed = scene.parts[index]
        self.scene = scene
        self.index = index
        self.time_s = placed.arrive_s + v.capture_s
        self.settings = dataclasses.replace(
            ToolPathSettings(
                offset_m=v.offset_m,
                pieces=v.pieces,
                tilt_deg=v.tilt_deg,
                height_m=v.height_m,
                approach_m=v.approach_m,
                b_mode=v.b_mode,
                b_azimuth_deg=v.b_azimuth_deg,
                start_near_m=v.start_near_m,
            ),
            **dict(placed.tool),  # the part's own program, where it has one
        )
        self.camera = scene.camera.model()
        self.z_top_m = placed.position_m[2] + placed.part.thickness_m
        # one part: "held_camera.png"; several: "held_part2_camera.png"
        self.tag = "" if len(scene.parts) == 1 else f"_part{index + 1}"

    def take(
        self, image: np.ndarray, t_s: float, q7_m: float, folder: Path | None, tag: str
    ) -> CaptureResult:
        """Plan the path from ``image`` (BGR) taken at ``t_s`` with the axis at ``q7_m``."""
        contour_px, _, cell_segments = plan_image(image, self.camera, self.z_top_m, self.settings)
        axis = self.scene.axis
        # The camera sees the cell frame (the base frame at q7 = 0); on a conveyor, the
        # base frame itself, with the part ridden along by q7.
        q7_seen = q7_m if axis.kind == "conveyor" else 0.0
        segments = [
            Waypoints(axis.to_path(w.r, q7_seen), axis.rotate_to_path(w.a),
                      axis.rotate_to_path(w.b), w.label)
            for w in cell_segments
        ]
        saved = None
        if folder is not None:
            saved = folder / f"{tag}{self.tag}_camera.png"
            cv2.imwrite(str(saved), image)
            write_overlay(
                folder / f"{tag}{self.tag}_camera_overlay.png",
                image,
                self.camera,
                contour_px,
                cell_segments,
            )
        name = self.scene.parts[self.index].part.name
        return CaptureResult(t_s, q7_m, len(contour_px), segments, saved, self.index, name)


class PartsInTheLoop:
    """The scene's parts as they come: which one is in the cell (one at a time, each
    put in its place when it arrives), and the pictures due, each taken by the plant's
    camera and planned into a tool path.

    Args:
        scene: The scene (with ``[vision]``, its parts are photographed; without it,
            they are only shown in the cell).
        plant: Whose camera takes the pictures, and which shows the part present.
    """

    def __init__(self, scene: Scene, plant: Plant) -> None:
        self.plant = plant
        self.captures = (
            [Capture(scene, i) for i in range(len(scene.parts))] if scene.vision else []
        )
        self.arrivals = [p.arrive_s for p in scene.parts]
        self.present: int | None = 0 if self.arrivals and self.arrivals[0] <= 0.0 else None
        self.arrived_q7 = [scene.q7_start_m] * len(self.arrivals)  # q7 when each arrived
        plant.show_part(self.present, scene.q7_start_m)

    @property
    def pending(self) -> bool:
        """Pictures still to be taken (their paths are still to come)."""
        return bool(self.captures)

    @property
    def last_capture_s(self) -> float | None:
        return self.captures[-1].time_s if self.captures else None

    def arrive(self, t_s: float, q7_m: float) -> None:
        """At ``t_s`` the next part arrives (the last leaves) when its time has come."""
        if len(self.arrivals) <= 1 and self.present is not None:
            return
        now = bisect.bisect_right(self.arrivals, t_s + 1e-12) - 1
        if now >= 0 and now != self.present:
            self.present = now
            self.arrived_q7[now] = q7_m
            self.plant.show_part(now, q7_m)

    def due(self, t_s: float, q7_m: float, folder: Path | None, case: str) -> list[CaptureResult]:
        """The pictures due by ``t_s``, taken now with the axis at ``q7_m`` and planned
        (the image and its overlay saved in ``folder`` when given)."""
        shots = []
        while self.captures and t_s >= self.captures[0].time_s - 1e-12:
            cap = self.captures.pop(0)
            shot = cap.take(self.plant.render(), t_s, q7_m, folder, case)
            shots.append(dataclasses.replace(shot, q7_arrive_m=self.arrived_q7[cap.index]))
        return shots
