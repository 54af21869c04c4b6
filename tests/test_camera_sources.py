"""Real camera sources and parts that arrive by themselves: a recording made by the twin's
camera of the L plate carried in by the belt, resting, carried out, and then passing
through without a stop, written with cv2.VideoWriter (MJPG, lossy like a real camera's)
and read back through VideoCapture, as a real camera's frames are."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from shapely.geometry import Polygon

from twin.cli import main
from twin.files.scene import load_scene
from twin.sim.cell import Cell
from vision.arrival import ArrivalDetector
from vision.contours import VisionError
from vision.source import open_source

from .cellscenes import part_scene_text, write_scene

STEP_M = 0.025  # the belt's travel between frames while it moves
REST_FRAMES = 8


def _recording(tmp_path):
    """The scene, the video's path, and per frame the belt's q7 (None: no part)."""
    text = part_scene_text("lplate", position=(0.0, 0.75, 0.0), yaw_deg=10.0, camera_at=(0.0, 0.75))
    scene = load_scene(write_scene(tmp_path, "cam", text))
    moving_in = [round(-0.3 + STEP_M * k, 6) for k in range(13)]  # -0.3 .. 0
    moving_out = [round(STEP_M * k, 6) for k in range(1, 13)]  # .. +0.3
    through = [round(-0.3 + STEP_M * k, 6) for k in range(25)]  # -0.3 .. +0.3, no stop
    q7s = [None] * 4 + moving_in + [0.0] * REST_FRAMES + moving_out + [None] * 4 + through
    q7s += [None] * 4
    cam = scene.camera
    video = tmp_path / "belt.avi"
    writer = cv2.VideoWriter(
        str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (cam.width_px, cam.height_px)
    )
    assert writer.isOpened()
    q_arm = (-2.5, -1.2, 1.0, 0.0, 0.5, 0.0)  # the arm turned away, out of the view
    with Cell(scene, scene.twin) as cell:
        for q7 in q7s:
            cell.show_part(None if q7 is None else 0, 0.0)
            cell.reset(q_arm, 0.0 if q7 is None else q7)
            writer.write(cell.render()[:, :, ::-1].copy())
    writer.release()
    return scene, video, q7s


def _true_centroid_mm(scene) -> tuple[float, float]:
    """Where the twin put the plate's outline's centroid at rest (q7 = 0) [mm]."""
    placed = scene.parts[0]
    c = Polygon(placed.part.outline_m).centroid
    yaw = placed.yaw_rad
    x = placed.position_m[0] + math.cos(yaw) * c.x - math.sin(yaw) * c.y
    y = placed.position_m[1] + math.sin(yaw) * c.x + math.cos(yaw) * c.y
    return x * 1000.0, y * 1000.0


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return _recording(tmp_path_factory.mktemp("camera"))


def test_a_part_that_rests_arrives_once_and_one_that_passes_is_named(recording):
    scene, video, q7s = recording
    cam = scene.camera
    events = []
    with open_source(f"file:{video}", (cam.width_px, cam.height_px)) as src:
        detector = ArrivalDetector(scene.vision.arrival if scene.vision else None)
        frames = 0
        while (frame := src.read()) is not None:
            frames += 1
            events += [(e.kind, frame.index, e) for e in detector.update(frame)]
    assert frames == len(q7s)
    kinds = [k for k, _, _ in events]
    assert kinds == ["arrived", "left_unworked"], kinds
    _, at, arrived = events[0]
    rest_start = 4 + 13 - 1  # the last frame of the way in is the first at rest
    assert q7s[at] == 0.0 and at == rest_start + detector.settings.still_frames - 1
    # nothing while no part is in view: the second event comes when the view empties
    assert q7s[events[1][1]] is None and q7s[events[1][1] - 1] is not None
    z_top = scene.parts[0].position_m[2] + scene.parts[0].part.thickness_m
    seen = cam.model().pixels_to_plane(np.asarray([arrived.centroid_px]), z_top)[0][:2] * 1000.0
    true = _true_centroid_mm(scene)
    assert math.dist(seen, true) < 0.5, (seen, true)


def test_plan_from_a_recording_writes_one_path_per_part(recording, tmp_path, capsys):
    scene, video, _ = recording
    out = tmp_path / "planned"
    code = main(["plan", "--camera", f"file:{video}", "--scene", str(scene.path), "-o", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "arrived" in text and "left_unworked" in text and "1 part(s)" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "part1.frame.png",
        "part1.overlay.png",
        "part1.path.json",
    ]


def test_a_source_of_the_wrong_size_or_name_is_refused(recording, tmp_path):
    scene, video, _ = recording
    with (
        open_source(f"file:{video}", (1280, 960)) as src,
        pytest.raises(VisionError, match="640 x 480"),
    ):
        src.read()
    with pytest.raises(VisionError, match="expected device:N"):
        open_source("webcam", (640, 480))
    with pytest.raises(VisionError, match="no such file"):
        open_source(f"file:{tmp_path / 'none.avi'}", (640, 480))
