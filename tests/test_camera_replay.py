"""A run whose pictures come from a camera, not from the scene: a recording made by the
twin's camera of parts brought in by the belt (MJPG through cv2.VideoWriter, read back
through VideoCapture as a real camera's frames are), replayed on the run's clock. Nobody
tells the run when a part comes: each part that rests in view is detected once, where
the twin put it, planned, copied into the twin, and its contour is tracked; nothing is
detected while no part is in view, and a part that passes without resting is named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes import movable_text
from twin.case.loop import run_case
from twin.files.scene import load_scene
from twin.plants.devices import open_scene_conveyor, open_scene_robot
from twin.plants.twin import TwinPlant
from twin.runfolder.layout import CaseLog

from . import contents
from .lockstepruns import assert_nothing_of_ours, run_system
from .machine import real_time
from .recordings import arriving, record_belt
from .test_camera_in_the_loop import _scene as lplate_scene
from .test_camera_sources import _true_centroid_mm
from .test_lockstep_conveyor import _Until

FPS = 10.0
EMPTY, MOVING, REST = 4, 6, 8


def _kinds(events) -> list[str]:
    camera = {"part_arrived", "two_parts", "part_left_unworked", "part_unreachable"}
    return [e.kind for e in events if e.kind in camera]


@pytest.fixture(scope="module")
def lplate_recording(tmp_path_factory):
    """The L plate brought in and resting, the view empty, a plate passing through
    without stopping, the view empty."""
    folder = tmp_path_factory.mktemp("replay")
    scene = lplate_scene(folder, capture_s=0.0)
    frames = arriving(0, EMPTY, MOVING, 0.03, REST) + [(None, 0.0)] * 3
    frames += [(0, round(-0.3 + 0.05 * k, 6)) for k in range(13)] + [(None, 0.0)] * 3
    return scene, record_belt(scene, folder / "belt.avi", frames, FPS), frames


def test_a_replayed_recording_drives_the_twin_run(lplate_recording, tmp_path):
    scene, video, frames = lplate_recording
    plant = TwinPlant(scene)
    try:
        with CaseLog(tmp_path / "held.csv") as log:
            res = run_case(scene, "held", (0, -1, 1), log, plant=plant, camera=f"file:{video}")
        copies = len(plant.cell._parts) - len(scene.parts)
    finally:
        plant.close()
    assert res.completed
    assert _kinds(res.events) == ["part_arrived", "part_left_unworked"], res.events
    arrived = next(e for e in res.events if e.kind == "part_arrived")
    still = scene.vision.arrival.still_frames
    first_rest = EMPTY + MOVING  # the first frame at rest
    assert arrived.time_s == pytest.approx((first_rest + still - 1) / FPS)
    left = next(e for e in res.events if e.kind == "part_left_unworked")
    passing = EMPTY + MOVING + REST + 3  # its first frame (at -0.3 m: not yet in view)
    assert passing < round(left.time_s * FPS) < len(frames)  # said as it leaves the view
    (shot,) = res.captures
    assert shot.seen is not None and shot.path_at_s == pytest.approx(arrived.time_s, abs=0.01)
    seen_mm = np.asarray(shot.seen.centroid_m[:2]) * 1000.0
    assert math.dist(seen_mm, _true_centroid_mm(scene)) < 0.5, seen_mm
    # the twin's copy: in the loop's cell, and its render over the frame
    assert copies == 1
    assert shot.seen.twin_vs_camera.is_file() and shot.seen.twin_vs_camera_px < 1.0
    contents.mesh(tmp_path / "held_seen1.obj")
    contents.picture(tmp_path / "held_seen1_camera_overlay.png")
    # its contour tracked: the twin's tool on the seen part's path
    (contour,) = res.contours
    assert contour[2] - contour[1] > 0.3  # the plate's contour, about 0.45 m
    D = res.summary()["D_contour_max_mm"]
    assert D is not None and D < 1.0, D


def test_a_part_out_of_reach_is_an_event_not_a_crash(lplate_recording, tmp_path):
    """The same recording with the camera 1.5 m further along (the arm's reach is 0.8 m):
    the plate is seen, its path is out of reach at every q7: ``part_unreachable``, and
    the run goes on without it."""
    scene, video, _ = lplate_recording
    text = scene.path.read_text()
    far = text.replace("position_m = [0.0, 0.75, 0.45]", "position_m = [0.0, 2.25, 0.45]")
    far = far.replace("target_m = [0.0, 0.75, 0.0]", "target_m = [0.0, 2.25, 0.0]")
    assert far != text
    (tmp_path / "far.toml").write_text(far)
    res = run_case(load_scene(tmp_path / "far.toml"), "held", (0, -1, 1), camera=f"file:{video}")
    assert res.completed and not res.captures
    kinds = _kinds(res.events)
    assert kinds[0] == "part_unreachable", res.events
    detail = next(e.detail for e in res.events if e.kind == "part_unreachable")
    assert "out of reach at every q7" in detail


def _cover_scene(tmp_path):
    """The default job's cover alone, the arm waiting by point 1 (not going round points 2
    and 3 first: the contour starts 23 s in, not a minute). At the scene's 25 mm/s: at 50
    mm/s the robot and the twin part by 1.8 deg in the joints (0.7 mm at the tool) where
    the contour begins, and the run stops there (the emulated servo and the twin's
    drives lag differently; issue 17's)."""
    text = movable_text("rv2fb_cell.toml")
    text = text[: text.index("[[part]]\n# The production")] + text[text.index("[camera]") :]
    text = text[: text.index("[[path.segment]]\narrive_s = 0.5")]
    two_three = text[text.index('  { label = "2"') : text.index("]\n", text.index('label = "3"'))]
    # the arm waits by point 1, out of the view
    wait = '  { label = "1b", r_m = [0.1179, 0.2869, 0.2138], a = [0.0000, 0.0000, -1.0000], '
    text = text.replace(two_three, wait + "b = [0.9989, 0.0472, 0.0000] },\n")
    path = tmp_path / "cover.toml"
    path.write_text(text)
    return load_scene(path)


class _OnTheContour(_Until):
    """Ends itself ``after_s`` after the tool first came down to within a millimetre of
    the part's top face (the contour starts a little later: the tool slows for the bend
    onto it over its last millimetre, 0.13 s); 1.4 s into the contour q4 reaches its
    limit on this shortened path (the default job's goes round points 2 and 3 first)."""

    after_s = 1.0
    z_face_m = 0.0
    on_at: int | None = None

    def actuate(self, q_ref, q7_ref_m, q7_vel_m_s):
        super().actuate(q_ref, q7_ref_m, q7_vel_m_s)
        if self.on_at is None and self.tcp_base()[2] < self.z_face_m + 0.001:
            self.on_at = self.periods
        dt = self.scene.control.dt_s
        if self.on_at is not None and (self.periods - self.on_at) * dt >= self.after_s:
            self._stop("the test's end")


def _lockstep_replay(tmp_path):
    scene = _cover_scene(tmp_path)
    video = record_belt(scene, tmp_path / "cover.avi", arriving(0, 3, 4, 0.04, 10), FPS)
    plant = _OnTheContour(
        scene, open_scene_robot(scene, "emulator"), open_scene_conveyor(scene, "emulator")
    )
    placed = scene.parts[0]
    plant.z_face_m = placed.position_m[2] + placed.part.thickness_m
    plant.until_s = 60.0  # a bound: the contour starts about 23 s in
    (tmp_path / "run").mkdir(exist_ok=True)
    twin_cell = plant.twin.cell
    res, rows = run_system(scene, tmp_path / "run", plant, camera=f"file:{video}")
    assert plant.stop_reason == "the test's end", plant.report()
    # The robot and the twin part by 0.31 deg in the joints (0.5 mm at the tool) at the
    # contour's first corner, over the 0.3 deg warning, at any tool speed tried (at 50
    # mm/s by 1.8 deg, a stop): the emulated servo and the twin's drives lag differently
    # there (issue 17's honest drives). Warned, well under the 1.7 deg stop.
    assert_nothing_of_ours(plant, joint_warnings_under_deg=0.8)
    assert _kinds(res.events) == ["part_arrived"], res.events
    arrived = next(e for e in res.events if e.kind == "part_arrived")
    assert arrived.time_s == pytest.approx((3 + 4 + scene.vision.arrival.still_frames - 1) / FPS)
    (shot,) = res.captures
    seen_mm = np.asarray(shot.seen.centroid_m[:2]) * 1000.0
    assert math.dist(seen_mm, _true_centroid_mm(scene)) < 0.5, seen_mm
    assert len(twin_cell._parts) == len(scene.parts) + 1  # the copy, in the twin
    assert len(res.contours) == 1
    on = [r for r in rows if r["contour_part"] == "1"]
    assert len(on) * scene.control.dt_s > 0.7, len(on)  # its first 0.87 s (measured)
    assert max(float(r["D_robot_mm"]) for r in on) < 1.0  # the robot's tool on it
    assert max(float(r["D_mm"]) for r in on) < 1.0  # and the twin's
    # The end-to-end figure in a hardware run: the robot's own tool against the edge the
    # camera saw (a recording: the part's true edge is not known, so no D_part), within
    # the path's share and the tracking's
    (contour,) = res.summary()["contours"]
    assert contour["D_part_max_mm"] is None and contour["budget"]["vision_max_mm"] is None
    seen = contour["D_part_robot_max_mm"]
    assert seen is not None and 0.0 < seen <= contour["budget"]["path_max_mm"] + 1.0
    assert contour["D_part_robot_p95_mm"] <= seen


def test_a_replayed_recording_drives_the_lockstep_run(tmp_path):
    real_time(lambda folder: _lockstep_replay(folder))
