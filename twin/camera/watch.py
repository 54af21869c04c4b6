"""A real camera in a run: the camera worker's side (:mod:`twin.camera.worker`).

The worker reads the source's frames (a camera, or a recording replayed on the run's
clock), watches them for parts that arrive (:class:`vision.arrival.ArrivalDetector`) and,
for each, plans its path from the frame it arrived in, checks that the arm can reach it,
and makes the twin's copy of it: the seen contour extruded at the scene part's thickness
(trimesh), written as a mesh the loop's twin shows where the camera saw it. The twin's
render of that copy is laid over the real frame (``*_twin_vs_camera.png``), and how far
the two outlines lie apart is measured.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import trimesh
from shapely.geometry import Polygon

from control.errors import KinematicsError, UnreachableError
from control.kinematics import ik
from twin.files.scene import Scene
from vision.arrival import ArrivalDetector, SceneEvent
from vision.contours import VisionError, find_part_contours
from vision.source import Frame, VideoSource, open_source

__all__ = [
    "Look",
    "SeenPart",
    "SeenParts",
    "Watcher",
    "reach_gap",
    "seen_part_mesh",
    "twin_vs_camera",
]

_MESH_SIMPLIFY_M = 0.0002  # the twin's copy of a seen part: its outline to 0.2 mm
_REACH_Q7_STEPS = 41


@dataclass(frozen=True)
class Look:
    """The loop's request: look at the frames taken up to ``t_s`` (the run's clock), the
    cell as it is then (joints ``q``, the axis at ``q7_m``), the path's end then."""

    seq: int
    t_s: float
    q: tuple[float, ...]
    q7_m: float
    end: object  # control.path.PathEnd


def seen_part_mesh(contour_m: np.ndarray, z_top_m: float, thickness_m: float) -> trimesh.Trimesh:
    """The part as the camera saw it: its contour (cell frame, on the top face) extruded
    down by ``thickness_m``."""
    poly = Polygon(np.asarray(contour_m)[:, :2]).buffer(0).simplify(_MESH_SIMPLIFY_M)
    if poly.geom_type != "Polygon" or poly.area <= 0.0:
        poly = max(getattr(poly, "geoms", [poly]), key=lambda g: g.area)
    mesh = trimesh.creation.extrude_polygon(poly, thickness_m)
    mesh.apply_translation((0.0, 0.0, z_top_m - thickness_m))
    return mesh


def reach_gap(scene: Scene, config: tuple[int, int, int], segments) -> str | None:
    """None when every knot of the path (path frame) is reached in configuration
    ``config`` with q1..q6 within their limits at some q7 within its own; else which
    knot is not, in words (a part the arm cannot reach: the run goes on without it)."""
    lim = scene.limits
    lo, hi = np.asarray(lim.lower[:6]), np.asarray(lim.upper[:6])
    q7s = np.linspace(lim.lower[6], lim.upper[6], _REACH_Q7_STEPS)
    geom, axis = scene.robot.geometry, scene.axis
    for w in segments:
        for k in range(len(w.r)):
            a, b = axis.rotate(np.asarray(w.a[k])), axis.rotate(np.asarray(w.b[k]))
            if not any(
                _reaches(geom, axis.to_base(np.asarray(w.r[k]), q7), a, b, config, lo, hi)
                for q7 in q7s
            ):
                x, y, z = (1000.0 * v for v in w.r[k])
                return (
                    f"its point {k + 1} ({w.label[k] if k < len(w.label) else ''}) at "
                    f"({x:.1f}, {y:.1f}, {z:.1f}) mm is out of reach at every q7 in "
                    f"[{lim.lower[6]:.3f}, {lim.upper[6]:.3f}] m"
                )
    return None


def _reaches(geom, r, a, b, config, lo, hi) -> bool:
    try:
        q = ik(geom, r, a, b, config)
    except UnreachableError:
        return False
    except KinematicsError:  # a singular pose: reached
        return True
    return bool(np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9))


class Watcher:
    """The source's frames, watched for arriving parts (the worker's half of a run with a
    real camera).

    Args:
        scene: The scene (its ``[camera]`` size, fps, exposure; ``[vision]`` arrival).
        spec: The source (``device:N``, ``file:...``).
        parts: Stop watching after this many parts (None: until the source ends).
    """

    def __init__(self, scene: Scene, spec: str, parts: int | None) -> None:
        cam = scene.camera
        self.source: VideoSource | None = open_source(
            spec, (cam.width_px, cam.height_px), cam.fps, cam.exposure
        )
        self.detector = ArrivalDetector(scene.vision.arrival)
        self.parts_left = parts
        self.frames = 0
        self._next: Frame | None = None
        self._t0: float | None = None  # a live camera's clock at the run's 0

    @property
    def ended(self) -> bool:
        return self.source is None

    def look(self, t_s: float) -> list[SceneEvent]:
        """The events of the frames taken by ``t_s``: a recording's frames are due at
        their own times (frame k at k / fps from the run's start); a camera's latest frame
        is read (the run's 0 is its first)."""
        events: list[SceneEvent] = []
        while self.source is not None:
            frame = self._frame(t_s)
            if frame is None:
                break
            self.frames += 1
            for e in self.detector.update(frame):
                events.append(e)
                if e.kind == "arrived" and self.parts_left is not None:
                    self.parts_left -= 1
                    if self.parts_left <= 0:
                        self.close()
                        return events
            if self.source is not None and self.source.live:
                break  # one frame a look: the device gives them at its own rate
        return events

    def _frame(self, t_s: float) -> Frame | None:
        src = self.source
        if src.live:
            frame = src.read()
            if frame is None:
                self.close()
                return None
            if self._t0 is None:
                self._t0 = frame.time_s - t_s
            return Frame(frame.image, frame.index, frame.time_s - self._t0)
        if self._next is None:
            self._next = src.read()
            if self._next is None:
                self.close()
                return None
        if self._next.time_s > t_s + 1e-9:
            return None
        frame, self._next = self._next, None
        return frame

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
            self.source = None


def twin_vs_camera(
    path: Path, frame: np.ndarray, render_bgr: np.ndarray, contour_px: np.ndarray
) -> float | None:
    """The twin's render laid over the camera's frame, the camera's contour in green and
    the twin's copy's outline in magenta, into ``path``; returns the mean distance between
    the two outlines [px] (None when the twin's copy is not found in its render)."""
    out = cv2.addWeighted(frame, 0.5, render_bgr, 0.5, 0.0)
    seen = np.round(contour_px).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(out, [seen], True, (0, 220, 0), 1, cv2.LINE_AA)
    try:
        twin = find_part_contours(render_bgr)[0]
    except VisionError:
        twin = None
    mean_px = None
    if twin is not None:
        cv2.polylines(
            out,
            [np.round(twin).astype(np.int32).reshape(-1, 1, 2)],
            True,
            (255, 0, 255),
            1,
            cv2.LINE_AA,
        )
        poly = twin.astype(np.float32).reshape(-1, 1, 2)
        d = [abs(cv2.pointPolygonTest(poly, (float(x), float(y)), True)) for x, y in contour_px]
        mean_px = float(np.mean(d))
        cv2.putText(
            out,
            f"camera (green) vs twin (magenta): {mean_px:.2f} px mean",
            (10, 24),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    cv2.imwrite(str(path), out)
    return None if mean_px is None or not math.isfinite(mean_px) else mean_px


@dataclass(frozen=True)
class SeenPart:
    """A part a real camera saw arrive (not one the scene put there).

    Attributes:
        frame_index: The frame it arrived in.
        centroid_m: Its centroid on the top face (cell frame, the axis where it was
            seen) [m].
        mesh: The twin's copy of it (the seen contour extruded), in the run folder.
        outline_path_m: Its outline (simplified) in the path frame [m], for the report.
        twin_vs_camera: The twin's render of the copy over the frame (None: not made).
        twin_vs_camera_px: Mean distance between the camera's and the twin's outline
            [px] (None: the twin's copy not found in its render).
    """

    frame_index: int
    centroid_m: tuple[float, float, float]
    mesh: Path
    outline_path_m: list[list[float]]
    twin_vs_camera: Path | None = None
    twin_vs_camera_px: float | None = None

    def summary(self) -> dict[str, object]:
        return {
            "frame": self.frame_index,
            "centroid_m": [round(v, 6) for v in self.centroid_m],
            "mesh": self.mesh.name,
            "outline_path_m": [[round(v, 5) for v in p] for p in self.outline_path_m],
            "twin_vs_camera": self.twin_vs_camera.name if self.twin_vs_camera else None,
            "twin_vs_camera_px": None
            if self.twin_vs_camera_px is None
            else round(self.twin_vs_camera_px, 3),
        }


class SeenParts:
    """What the worker does with a real camera's events: an arrived part planned, checked
    for reach, copied into the twin; every event told to the loop.

    Args:
        scene: The scene. config: The run's configuration K.
        captures: The scene parts' :class:`twin.camera.capture.Capture` (the k-th seen part
            is planned with the k-th, the last beyond).
        cell: The worker's own cell (the twin's copy is rendered in it).
        folder: Where the files go (None: a temporary folder). case: Their prefix.
        done: Called with (job, the capture's result, the path's end) for an arrived
            part whose path is to be sent.
    """

    def __init__(self, scene, config, captures, cell, folder, case, done) -> None:
        self.scene, self.config, self.captures, self.cell = scene, config, captures, cell
        self.case, self.done = case, done
        self._tmp = None
        if folder is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="twincell-seen-")
            folder = Path(self._tmp.name)
        self.folder = Path(folder)
        self.arrived = 0

    def event(self, conn, e, look: Look) -> int:
        """Tell the loop of event ``e``; an arrival is planned and its answer sent."""
        f = e.frame
        if e.kind != "arrived":
            name = {"two_parts": "two_parts", "left_unworked": "part_left_unworked"}[e.kind]
            detail = (
                "two parts in view: neither is taken"
                if e.kind == "two_parts"
                else "a part passed through the view without keeping still"
            )
            conn.send(("event", name, f.time_s, f"{detail} (frame {f.index})"))
            return 0
        self.arrived += 1
        n = self.arrived
        cap = self.captures[min(n - 1, len(self.captures) - 1)]
        tag = f"_seen{n}"
        shot = cap.take(f.image, f.time_s, look.q7_m, self.folder, self.case, e.contour_px, tag)
        centroid = cap.camera.pixels_to_plane(np.asarray([e.centroid_px]), cap.z_top_m)[0]
        x, y = centroid[0] * 1000.0, centroid[1] * 1000.0
        gap = reach_gap(self.scene, self.config, shot.segments)
        if gap is not None:
            detail = f"part {n} at ({x:.1f}, {y:.1f}) mm (frame {f.index}): {gap}"
            conn.send(("event", "part_unreachable", f.time_s, detail))
            return 0
        placed = self.scene.parts[cap.index]
        contour_m = cap.camera.silhouette_to_part(e.contour_px, cap.z_top_m, cap.thickness_m)
        mesh = seen_part_mesh(contour_m, cap.z_top_m, placed.part.thickness_m)
        mesh_file = self.folder / f"{self.case}{tag}.obj"
        mesh.export(mesh_file)
        index = self.cell.add_part(mesh_file, placed.part.colour)
        self.cell.reset(look.q, look.q7_m)
        self.cell.show_part(index, look.q7_m)
        render = self.cell.render()[:, :, ::-1].copy()
        overlay = self.folder / f"{self.case}{tag}_twin_vs_camera.png"
        apart_px = twin_vs_camera(overlay, f.image, render, e.contour_px)
        ring = np.asarray(Polygon(contour_m[:, :2]).buffer(0).simplify(0.0005).exterior.coords)
        ring3 = np.column_stack([ring, np.full(len(ring), cap.z_top_m)])
        q7_seen = look.q7_m if self.scene.axis.kind == "conveyor" else 0.0
        outline = self.scene.axis.to_path(ring3, q7_seen).tolist()
        part = SeenPart(
            f.index, tuple(float(v) for v in centroid), mesh_file, outline, overlay, apart_px
        )
        shot = dataclasses.replace(
            shot, part_index=n - 1, seen=part, part_name=f"{placed.part.name} (seen)"
        )
        job = -n  # the worker's own jobs: negative, the loop's are positive
        conn.send(
            (
                "event",
                "part_arrived",
                f.time_s,
                f"part {n} at ({x:.1f}, {y:.1f}) mm, frame {f.index}",
            )
        )
        self.done(job, shot, look.end)
        return job
