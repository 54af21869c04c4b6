"""One picture of a part turned into its tool path: :class:`Capture` plans it (the vision
pipeline, :func:`vision.plan.plan_image`, the path frame, the picture and its overlay
saved), :class:`CaptureResult` is what it gave. The camera's worker process
(:mod:`twin.camera.worker`) runs it out of the control loop."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from control.errors import TwincellError
from control.path import Waypoints
from twin.camera.against_drawing import check_seen_part, drawing_in_cell, write_profile
from twin.camera.watch import SeenPart
from twin.files.scene import Scene
from vision.contours import ContourSettings, NarrowFeatureWarning, find_parts
from vision.plan import seen_contour, write_overlay
from vision.toolpath import tool_path

_AREA_SAMPLED = ContourSettings(smooth_px=0.0)  # (see Capture.take)

__all__ = ["Capture", "CaptureResult"]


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
        path_at_s: When its path joined the program device's [s] (the worker's time to
            it; the same period in simulated time).
        seen: The part a real camera saw (its copy in the twin), or None.
        contour_m: The contour found, in the cell frame at the capture (N, 3) [m].
        z_top_m: The plane it was mapped to: the part's top [m].
        offset_m, height_m: The tool path's offset from the edge and height above it [m].
        narrow: What the vision said of gaps and tabs too narrow for the image
            (:class:`vision.NarrowFeatureWarning`): the contour closed or left them out.
        inspection: The part against its drawing (:meth:`inspection.Inspection.summary`,
            with the drawing's ``drawing`` summary), or None without a drawing.
        path_from: Where the path came from: ``image`` or ``drawing``.
        holes_m: The part's holes seen, each (M, 3) [m] on the plane of its top, the
            cell frame at the capture.
    """

    time_s: float
    q7_m: float
    contour_points: int
    segments: list[Waypoints]
    image: Path | None
    part_index: int = 0
    part_name: str = ""
    q7_arrive_m: float = 0.0
    path_at_s: float | None = None
    seen: SeenPart | None = None
    contour_m: np.ndarray | None = None
    z_top_m: float = 0.0
    offset_m: float = 0.0
    height_m: float = 0.0
    narrow: tuple[str, ...] = ()
    inspection: dict | None = None
    path_from: str = "image"
    holes_m: tuple[np.ndarray, ...] = ()

    @property
    def mismatch(self) -> bool:
        """The part does not match its drawing (its profile out of tolerance)."""
        return self.inspection is not None and self.inspection["verdict"] != "pass"

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            "part": self.part_index + 1,
            "part_name": self.part_name,
            "q7_arrive_m": round(self.q7_arrive_m, 6),
            "time_s": round(self.time_s, 6),
            "path_at_s": None if self.path_at_s is None else round(self.path_at_s, 6),
            "q7_m": round(self.q7_m, 6),
            "contour_points": self.contour_points,
            "holes_seen": len(self.holes_m),
            "spline_pieces": len(self.segments[1].r) - 1,
            "image": self.image.name if self.image else None,
        }
        if self.seen is not None:
            out["seen"] = self.seen.summary()
        if self.narrow:
            out["narrow_features"] = list(self.narrow)
        out["path_from"] = self.path_from
        if self.inspection is not None:
            out["inspection"] = self.inspection
        return out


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
        self.settings = v.tool_path(placed.tool)  # the part's own program over [vision]
        self.camera = scene.camera.model()
        self.z_top_m = placed.position_m[2] + placed.part.thickness_m
        self.thickness_m = placed.part.thickness_m
        self.path_from = v.path_from
        # one part: "held_camera.png"; several: "held_part2_camera.png"
        self.tag = "" if len(scene.parts) == 1 else f"_part{index + 1}"

    def take(
        self,
        image: np.ndarray,
        t_s: float,
        q7_m: float,
        folder: Path | None,
        tag: str,
        contour_px: np.ndarray | None = None,
        part_tag: str | None = None,
        q7_arrive_m: float | None = None,
    ) -> CaptureResult:
        """Plan the path from ``image`` (BGR) taken at ``t_s`` with the axis at ``q7_m``
        (``contour_px``: the part's contour when already found; ``part_tag``: the files'
        part tag, else the scene part's; ``q7_arrive_m``: the axis when the part arrived,
        None: at the picture). A part with a drawing is inspected against it first, and
        with ``[vision] path_from = "drawing"`` its path is the drawing's outline placed
        where the camera saw it."""
        placed = self.scene.parts[self.index]
        contour_px, contour_m, holes_px, holes_m, narrow = self._seen(image, contour_px)
        part = self.tag if part_tag is None else part_tag
        inspection, ring = None, contour_m
        if placed.check is not None:
            located = self._located(q7_m, q7_arrive_m)
            result = check_seen_part(placed, contour_m, located, holes_m)
            inspection = {**result.summary(), "drawing": placed.check.drawing.summary()}
            if folder is not None:
                write_profile(folder / f"{tag}{part}_profile.csv", result)
            if self.path_from == "drawing":
                ring = drawing_in_cell(placed.check, inspection["pose"])
        cell_segments = tool_path(ring, self.z_top_m, self.settings)
        axis = self.scene.axis
        # The camera sees the cell frame (the base frame at q7 = 0); on a conveyor, the
        # base frame itself, with the part ridden along by q7.
        q7_seen = q7_m if axis.kind == "conveyor" else 0.0
        segments = [
            Waypoints(
                axis.to_path(w.r, q7_seen),
                axis.rotate_to_path(w.a),
                axis.rotate_to_path(w.b),
                w.label,
                None if w.end_tangent is None else axis.rotate_to_path(w.end_tangent),
            )
            for w in cell_segments
        ]
        saved = None
        if folder is not None:
            saved = folder / f"{tag}{part}_camera.png"
            cv2.imwrite(str(saved), image)
            write_overlay(
                folder / f"{tag}{part}_camera_overlay.png",
                image,
                self.camera,
                contour_px,
                cell_segments,
                holes_px,
            )
        name = self.scene.parts[self.index].part.name
        st = self.settings
        return CaptureResult(
            t_s,
            q7_m,
            len(contour_px),
            segments,
            saved,
            self.index,
            name,
            contour_m=np.asarray(contour_m),
            z_top_m=self.z_top_m,
            offset_m=st.offset_m,
            height_m=st.height_m,
            narrow=narrow,
            inspection=inspection,
            path_from=self.path_from,
            holes_m=holes_m,
        )

    def _seen(self, image: np.ndarray, contour_px: np.ndarray | None) -> tuple:
        """The part in ``image``: its contour in pixels (``contour_px`` when already
        found) and on its top's plane, its holes in pixels and there (looked for where the
        part has a drawing to check them against, or its contour is still to find), and
        what the vision said of features too narrow for the image."""
        cam = self.scene.camera
        placed = self.scene.parts[self.index]
        # the twin's picture gathers each pixel over its area: its edges have no render's
        # staircase to smooth, whatever their phase against the pixels (where an edge lies
        # on a sample boundary it shows no grey, and the vision would take it for a
        # render's hard edge)
        area = cam.samples_per_px > 1 or cam.area_edges
        holes_px: tuple[np.ndarray, ...] = ()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", NarrowFeatureWarning)
            if contour_px is None or placed.check is not None:  # (the holes: checked)
                found = find_parts(image, _AREA_SAMPLED if area else None)[0]
                holes_px = found.holes
                contour_px = found.outer if contour_px is None else contour_px
            contour_px, contour_m = seen_contour(
                image, self.camera, self.z_top_m, contour_px, self.thickness_m
            )
        holes_m = tuple(
            self.camera.hole_to_part(h, self.z_top_m, self.thickness_m) for h in holes_px
        )
        said = (str(w.message) for w in caught if w.category is NarrowFeatureWarning)
        return contour_px, contour_m, holes_px, holes_m, tuple(dict.fromkeys(said))

    def _located(self, q7_m: float, q7_arrive_m: float | None) -> tuple[float, float, float]:
        """Where the scene put the part, at the picture (on a belt: carried on since it
        arrived) [m, m, rad]."""
        placed = self.scene.parts[self.index]
        x, y = placed.position_m[0], placed.position_m[1]
        axis = self.scene.axis
        if axis.kind == "conveyor":
            ride = q7_m - (q7_m if q7_arrive_m is None else q7_arrive_m)
            x += ride * float(axis.direction[0])
            y += ride * float(axis.direction[1])
        return x, y, placed.yaw_rad
