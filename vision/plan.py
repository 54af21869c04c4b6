"""From camera images to path files: contour, tool path, an overlay for a person to check.

The path file (JSON, ``format`` = ``twincell-path/1``) holds the frame it is in, its
source, the settings, the contour and the segments (each a list of ``{label, r_m, a,
b}``), ready to be appended to a program device's path.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from control.path import Waypoints
from vision.arrival import ArrivalDetector, SceneEvent
from vision.camera import CameraModel
from vision.contours import VisionError, find_part_contours
from vision.source import VideoSource
from vision.toolpath import ToolPathSettings, contour_path_error, tool_path

__all__ = [
    "PATH_FORMAT",
    "PlannedPart",
    "load_path_file",
    "plan_arrivals",
    "plan_image",
    "seen_contour",
    "write_overlay",
    "write_path_file",
]

PATH_FORMAT = "twincell-path/1"


def seen_contour(
    image: np.ndarray,
    camera: CameraModel,
    z_top_m: float,
    contour_px: np.ndarray | None = None,
    thickness_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The largest part's contour in ``image``, in pixels and in metres on the plane of its
    top (see :func:`plan_image`)."""
    camera.check_image(image)
    if contour_px is None:
        contour_px = find_part_contours(image)[0]
    return contour_px, camera.silhouette_to_part(contour_px, z_top_m, thickness_m)


def plan_image(
    image: np.ndarray,
    camera: CameraModel,
    z_top_m: float,
    settings: ToolPathSettings,
    contour_px: np.ndarray | None = None,
    thickness_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, list[Waypoints]]:
    """The largest part's contour in pixels and in metres, and its tool path
    (``contour_px``: the part's contour in ``image`` when already found; ``thickness_m``:
    the part's, so that the sides the camera sees are not taken for its top, see
    :meth:`vision.camera.CameraModel.silhouette_to_part`)."""
    contour_px, contour_m = seen_contour(image, camera, z_top_m, contour_px, thickness_m)
    return contour_px, contour_m, tool_path(contour_m, z_top_m, settings)


def write_path_file(
    path: Path,
    segments: list[Waypoints],
    contour_m: np.ndarray,
    settings: ToolPathSettings,
    source: dict[str, str],
) -> None:
    data = {
        "format": PATH_FORMAT,
        "frame": "cell: the arm's base frame at q7 = 0, metres",
        "source": source,
        "settings": asdict(settings),
        # how far the program device's spline strays from the (offset) contour, reached
        "path_error_mm": round(contour_path_error(contour_m, segments, settings) * 1000.0, 5),
        "contour_m": np.round(contour_m, 7).tolist(),
        "segments": [
            {
                "points": [
                    {
                        "label": w.label[i] if i < len(w.label) else "",
                        "r_m": np.round(w.r[i], 7).tolist(),
                        "a": np.round(w.a[i], 9).tolist(),
                        "b": np.round(w.b[i], 9).tolist(),
                    }
                    for i in range(len(w.r))
                ],
                # the direction the segment ends in (null: a natural end)
                "end_tangent": (
                    None if w.end_tangent is None else np.round(w.end_tangent, 9).tolist()
                ),
            }
            for w in segments
        ],
    }
    Path(path).write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def load_path_file(path: Path) -> list[Waypoints]:
    """The segments of a path file, as :class:`control.path.Waypoints`."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise VisionError(f"{path}: cannot read the path file ({e})") from e
    if data.get("format") != PATH_FORMAT:
        raise VisionError(f"{path}: expected format {PATH_FORMAT!r}, got {data.get('format')!r}")
    out = []
    for seg in data["segments"]:
        pts = seg["points"]
        out.append(
            Waypoints(
                np.array([p["r_m"] for p in pts]),
                np.array([p["a"] for p in pts]),
                np.array([p["b"] for p in pts]),
                tuple(p["label"] for p in pts),
                None if seg.get("end_tangent") is None else np.array(seg["end_tangent"]),
            )
        )
    return out


def write_overlay(
    path: Path,
    image: np.ndarray,
    camera: CameraModel,
    contour_px: np.ndarray,
    segments: list[Waypoints],
    holes_px: tuple[np.ndarray, ...] = (),
) -> None:
    """The image with the detected contour and holes (green) and the tool path (red, its
    knots as dots, the start ringed) drawn on it."""
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    rings = [np.round(q).astype(np.int32).reshape(-1, 1, 2) for q in (contour_px, *holes_px)]
    cv2.polylines(out, rings, True, (0, 220, 0), 1, cv2.LINE_AA)
    knots = segments[1].r
    px = camera.project(knots)
    cv2.polylines(out, [np.round(px).astype(np.int32).reshape(-1, 1, 2)], True, (0, 0, 255), 1)
    for x, y in px:
        cv2.circle(out, (round(x), round(y)), 2, (0, 0, 255), -1)
    x0, y0 = px[0]
    cv2.circle(out, (round(x0), round(y0)), 7, (0, 0, 255), 1)
    cv2.putText(
        out, "start", (round(x0) + 9, round(y0) - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1
    )
    if not cv2.imwrite(str(path), out):
        raise VisionError(f"cannot write the overlay image {path}")


@dataclass(frozen=True)
class PlannedPart:
    """A part that arrived in a camera's view, and what was written for it."""

    number: int
    frame_index: int
    time_s: float
    centroid_m: tuple[float, float]
    path_file: Path
    overlay: Path
    frame_file: Path


def plan_arrivals(
    source: VideoSource,
    detector: ArrivalDetector,
    camera: CameraModel,
    z_top_m: float,
    settings: ToolPathSettings,
    folder: Path,
    parts: int | None = None,
    on_event: Callable[[SceneEvent], None] | None = None,
    thickness_m: float = 0.0,
) -> list[PlannedPart]:
    """Watch ``source`` until it ends (or ``parts`` parts have arrived): each part that
    arrives is planned from the frame it arrived in, and its path file (``partN.path.json``),
    overlay and frame (``partN.frame.png``) written to ``folder``; every event goes to
    ``on_event`` as it happens (``thickness_m``: see :func:`plan_image`)."""
    folder.mkdir(parents=True, exist_ok=True)
    out: list[PlannedPart] = []
    while parts is None or len(out) < parts:
        frame = source.read()
        if frame is None:
            break
        for event in detector.update(frame):
            if on_event is not None:
                on_event(event)
            if event.kind != "arrived":
                continue
            n = len(out) + 1
            contour_px, contour_m, segments = plan_image(
                frame.image, camera, z_top_m, settings, event.contour_px, thickness_m
            )
            stem = folder / f"part{n}"
            path_file, overlay = stem.with_suffix(".path.json"), Path(f"{stem}.overlay.png")
            frame_file = Path(f"{stem}.frame.png")
            if not cv2.imwrite(str(frame_file), frame.image):
                raise VisionError(f"cannot write the frame {frame_file}")
            source_info = {"camera_frame": str(frame.index), "time_s": f"{frame.time_s:.4f}"}
            write_path_file(path_file, segments, contour_m, settings, source_info)
            write_overlay(overlay, frame.image, camera, contour_px, segments)
            c = camera.pixels_to_plane(np.asarray([event.centroid_px]), z_top_m)[0]
            out.append(
                PlannedPart(
                    n,
                    frame.index,
                    frame.time_s,
                    (float(c[0]), float(c[1])),
                    path_file,
                    overlay,
                    frame_file,
                )
            )
    return out
