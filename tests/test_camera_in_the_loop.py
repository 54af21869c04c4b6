"""The camera in the loop: the path of the part on the conveyor is not known until the
camera takes its picture; the program device gets it then and the arm follows it."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Point

from twin.case.loop import run_case
from twin.files.scene import load_scene
from twin.runfolder.layout import CaseLog

from . import contents
from .cellscenes import part_scene_text, write_scene

HOME = """
[path]
[[path.segment]]
arrive_s = 0.0
points = [
  { label = "home", r_m = [0.40, 0.35, 0.35], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
  { label = "wait", r_m = [0.25, 0.50, 0.25], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
]
"""


# The L plate where the camera sees it whole, and the camera.
LPLATE_IN_VIEW = dict(
    position=(0.0, 0.75, 0.0),
    yaw_deg=10.0,
    camera_at=(0.0, 0.75),
    camera_height_m=0.45,
    size_px=(1280, 960),
)


def _scene(tmp_path, capture_s: float, q7_start_m: float = 0.0):
    text = part_scene_text(
        "lplate",
        **LPLATE_IN_VIEW,
        path=HOME,
        # Contours are followed slowly (the paper's experiment: 25 mm/s).
        replace={
            "tool_speed_m_s = 0.5 ": "tool_speed_m_s = 0.05",
            "q7_start_m = 0.0": f"q7_start_m = {q7_start_m}",
        },
    )
    text += f"""
[vision]
capture_s = {capture_s}
offset_mm = 2.0
approach_mm = 40.0
"""
    return load_scene(write_scene(tmp_path, "loop", text))


@pytest.mark.parametrize("q7_start_m", [0.0, 0.04])
def test_path_arrives_with_the_picture_and_is_followed(tmp_path, q7_start_m):
    """With the belt away from its zero when the part arrives and its picture is taken,
    the path still lands on the part: it is carried into the belt's frame (the path
    frame) by q7. The part is put at its place in the cell, so in the belt's frame it
    sits q7_start behind it."""
    scene = _scene(tmp_path, capture_s=5.0, q7_start_m=q7_start_m)
    # q7 held: the conveyor stands still while the arm waits, so the part stays in view.
    with CaseLog(tmp_path / "held.csv") as log:
        res = run_case(scene, "held", (0, -1, 1), log=log)
    shot = res.capture
    assert shot is not None and shot.time_s == pytest.approx(5.0)
    contents.picture(tmp_path / "held_camera.png", contents.camera_size(scene))
    contents.picture(tmp_path / "held_camera_overlay.png", contents.camera_size(scene))
    assert res.completed
    # b along the tangent turns the tool a full turn about a over a closed contour, so q6
    # passes its +-pi limit at one place of the contour (its limit, and the jump of its
    # wrap, touched again as the contour's tangent wavers by a fraction of a degree
    # there); nothing else may happen.
    assert res.events, "q6 must reach its limit on the contour"
    assert {(e.kind, e.joint) for e in res.events} <= {("joint_limit", 6), ("jump", 6)}
    rows = np.genfromtxt(tmp_path / "held.csv", delimiter=",", names=True)
    times = [e.time_s for e in res.events]
    assert min(times) > 5.0
    at = [int(np.argmin(np.abs(rows["t_s"] - t))) for t in times]
    where = np.column_stack([rows["x_m"][at], rows["y_m"][at]])
    assert np.max(np.linalg.norm(where - where[0], axis=1)) < 0.02, where  # the plate: 0.1 m
    # Before the picture the device had only the home move; it ran dry waiting.
    assert res.dry_periods > 0
    # What the tool followed: 2 mm outside the part's true outline.
    contour = (rows["t_s"] > 5.0) & (np.abs(rows["z_m"] - 0.008) < 1e-6)
    assert contour.sum() > 100
    yaw = np.radians(10.0)
    x, y = rows["x_m"][contour] + q7_start_m, rows["y_m"][contour] - 0.75
    local = np.column_stack([np.cos(yaw) * x + np.sin(yaw) * y, -np.sin(yaw) * x + np.cos(yaw) * y])
    ring = scene.part.part.polygon.exterior
    dist_mm = np.array([ring.distance(Point(px, py)) for px, py in local]) * 1000
    assert np.median(dist_mm) == pytest.approx(2.0, abs=0.5)


def _two_part_scene(tmp_path, second_arrives_s: float = 40.0):
    """lplate first, then cam (arriving at ``second_arrives_s``), both put at the same
    place under the camera; b fixed, so the wrist need not turn with the contour."""
    text = part_scene_text(
        "lplate",
        **LPLATE_IN_VIEW,
        path=HOME
        + f"""[[path.segment]]
arrive_s = {second_arrives_s + 0.1}
points = [
  {{ label = "wait again", r_m = [0.25, 0.50, 0.30], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] }},
]
""",
        replace={"tool_speed_m_s = 0.5 ": "tool_speed_m_s = 0.05"},
    )
    from scenes import SCENES_DIR

    text = text.replace("[part]\n", "[[part]]\n")
    text += f"""
[[part]]
file = "{SCENES_DIR / "parts" / "cam"}.toml"
position_m = [0.0, 0.75, 0.0]
yaw_deg = -20.0
arrive_s = {second_arrives_s}

[vision]
capture_s = 5.0
offset_mm = 2.0
approach_mm = 40.0
b_mode = "fixed"
b_azimuth_deg = 90.0
start_near_mm = [0.0, 600.0]
"""
    return load_scene(write_scene(tmp_path, "two_parts", text))


def test_parts_one_after_another_each_get_their_own_path(tmp_path):
    """q7 held (the parts stay where they were put, in the camera's view, whenever the
    picture is taken)."""
    scene = _two_part_scene(tmp_path)
    assert [p.part.name for p in scene.parts] == ["lplate", "cam"]
    with CaseLog(tmp_path / "held.csv") as log:
        res = run_case(scene, "held", (0, -1, 1), log=log)
    assert res.completed
    assert [c.part_index for c in res.captures] == [0, 1]
    assert [c.time_s for c in res.captures] == pytest.approx([5.0, 45.0])
    for n in (1, 2):
        contents.picture(tmp_path / f"held_part{n}_camera.png", contents.camera_size(scene))
        contents.picture(tmp_path / f"held_part{n}_camera_overlay.png", contents.camera_size(scene))
    # b fixed: no wrist turn over the contours, so no event at all
    assert res.events == []
    figures = res.summary()
    assert [c["part"] for c in figures["contours"]] == [1, 2]
    rows = np.genfromtxt(tmp_path / "held.csv", delimiter=",", names=True)
    for n, placed in zip((1, 2), scene.parts, strict=True):
        on = rows["contour_part"] == n
        assert on.sum() > 100
        # each contour lies 2 mm outside its own part (both were put at the same place)
        yaw = placed.yaw_rad
        x, y = rows["x_m"][on], rows["y_m"][on] - 0.75
        local = np.column_stack(
            [np.cos(yaw) * x + np.sin(yaw) * y, -np.sin(yaw) * x + np.cos(yaw) * y]
        )
        ring = placed.part.polygon.exterior
        dist_mm = np.array([ring.distance(Point(px, py)) for px, py in local]) * 1000
        assert np.median(dist_mm) == pytest.approx(2.0, abs=0.5)
        # the contour starts where the scene asked: nearest (0, 0.6) in the cell
        first = np.argmax(on)
        assert rows["y_m"][first] < 0.75
    # the second part's path came when it arrived, not before
    assert rows["t_s"][np.argmax(rows["contour_part"] == 2)] > 45.0


def test_arrivals_must_come_one_after_another(tmp_path):
    from twin.files.toml import DataFileError

    scene = _two_part_scene(tmp_path)
    bad = scene.path.read_text().replace("arrive_s = 40.0\n", "arrive_s = 0.0\n", 1)
    with pytest.raises(DataFileError, match=r"part\[1\]\.arrive_s"):
        load_scene(write_scene(tmp_path, "bad", bad))


def test_every_part_lies_on_the_belt_and_its_own_turn_is_checked(tmp_path):
    """The belt is made with its top at the first part's bottom: a part put 2 mm into
    it (the default job's L plate was) is refused, naming the part and both heights; a
    part's own ``turn_mm`` below 0 is refused too, and so is a ``tilt_mode`` of neither
    kind, the part's own or ``[vision]``'s."""
    from twin.files.toml import DataFileError

    text = _two_part_scene(tmp_path).path.read_text()
    second = "position_m = [0.0, 0.75, 0.0]\nyaw_deg = -20.0\n"
    assert text.count(second) == 1
    sunk = text.replace(second, second.replace("0.0]", "-0.002]"))
    with pytest.raises(DataFileError, match=r"part\[1\]\.position_m.*-2\.0 mm.*0\.0 mm"):
        load_scene(write_scene(tmp_path, "sunk", sunk))
    turned = text.replace(second, second + "turn_mm = -5.0\n")
    with pytest.raises(DataFileError, match=r"part\[1\]\.turn_mm"):
        load_scene(write_scene(tmp_path, "turned", turned))
    leaned = text.replace(second, second + 'tilt_mode = "radial"\n')
    with pytest.raises(DataFileError, match=r"part\[1\]\.tilt_mode.*across, fixed"):
        load_scene(write_scene(tmp_path, "leaned", leaned))
    leaned = text.replace('b_mode = "fixed"\n', 'b_mode = "fixed"\ntilt_mode = "radial"\n')
    with pytest.raises(DataFileError, match=r"vision\.tilt_mode"):
        load_scene(write_scene(tmp_path, "leaned2", leaned))
    fine = second + 'turn_mm = 5.0\ntilt_mode = "fixed"\ntilt_azimuth_deg = 90.0\n'
    scene = load_scene(write_scene(tmp_path, "fine", text.replace(second, fine)))
    tool = scene.vision.tool_path(scene.parts[1].tool)
    assert (tool.tilt_mode, tool.tilt_azimuth_deg) == ("fixed", 90.0)
    assert scene.vision.tool_path(scene.parts[0].tool).tilt_mode == "across"


def test_the_workers_answer_goes_in_messages_a_pipe_takes_in_one_write():
    """A camera's contour (a point a pixel: thousands) and the path's samples travel to
    the loop in messages under 16 KB each (the loop never waits on half a message), and
    come back whole."""
    import pickle
    import types

    from control.path import SplinePath
    from twin.camera.capture import CaptureResult
    from twin.camera.worker import CameraWorker, _prepared, _send_done
    from vision.toolpath import ToolPathSettings, tool_path

    outline = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    segments = tool_path(outline, 0.0, ToolPathSettings(pieces=39))
    contour = np.random.default_rng(1).random((3000, 3))
    shot = CaptureResult(1.0, 0.0, 3000, segments, None, contour_m=contour)
    sent = []
    conn = types.SimpleNamespace(send=sent.append)
    _send_done(conn, 7, shot, _prepared(SplinePath().end(), segments))
    assert max(len(pickle.dumps(m)) for m in sent) < 16 * 1024
    assert sum(m[0] == "contour" for m in sent) >= 8
    loop = types.SimpleNamespace(_partial={}, events=[])
    done = [CameraWorker._take(loop, m) for m in sent]
    (whole,) = [d for d in done if d is not None]
    assert np.array_equal(whole.shot.contour_m, contour)
    assert len(whole.prepared) == 3 and len(whole.prepared[1].s) > 1000
