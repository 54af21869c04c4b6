"""A scene built on another (``base = FILE``): the base's tables under the scene's own,
key by key; arrays replaced whole; the base's files found beside the base."""

from __future__ import annotations

import pytest

from scenes import SCENES_DIR
from twin.files.scene import load_scene
from twin.files.toml import DataFileError

PAPER = SCENES_DIR / "paper_sim.toml"
CELL = SCENES_DIR / "rv2fb_cell.toml"

SEGMENT = """
[[path.segment]]
arrive_s = 0.0
points = [
  { label = "1", r_m = [0.5, 0.5, 0.3], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
  { label = "2", r_m = [0.5, -0.5, 0.3], a = [0.0, 0.0, -1.0], b = [1.0, 0.0, 0.0] },
]
"""


def test_a_scene_in_another_folder_overrides_its_base_key_by_key(tmp_path):
    (tmp_path / "deep").mkdir()
    path = tmp_path / "deep" / "slow.toml"
    path.write_text(
        f'base = "{PAPER}"\nname = "slow"\n[control]\nv7_m_s = 0.1\n[axis]\nq7_max_m = 1.0\n'
        + SEGMENT
    )
    base, scene = load_scene(PAPER), load_scene(path)
    assert scene.name == "slow" and scene.control.v7_m_s == 0.1
    assert scene.limits.upper[6] == 1.0 and scene.limits.lower[6] == base.limits.lower[6]
    # the rest of each table is the base's
    assert scene.control.thresholds == base.control.thresholds
    assert scene.control.tool_speed_m_s == base.control.tool_speed_m_s
    assert scene.twin == base.twin and scene.robot == base.robot
    # the path's segments are the scene's alone (an array replaced whole)
    assert len(scene.segments) == 1 and len(scene.segments[0].waypoints.r) == 2


def test_the_bases_files_are_found_beside_the_base(tmp_path):
    """The cell names its robot, drive, parts and calibration relative to scenes/: a scene
    built on it elsewhere finds them all."""
    path = tmp_path / "cell.toml"
    path.write_text(f'base = "{CELL}"\nname = "moved"\n')
    base, scene = load_scene(CELL), load_scene(path)
    assert scene.robot == base.robot and scene.twin == base.twin
    assert [p.part.name for p in scene.parts] == [p.part.name for p in base.parts]
    assert scene.camera == base.camera


def test_a_base_of_a_base(tmp_path):
    (tmp_path / "one.toml").write_text(f'base = "{PAPER}"\nname = "one"\n[control]\nv7_m_s = 0.2\n')
    two = 'base = "one.toml"\nname = "two"\n[control]\ndq7_m = 0.002\n'
    (tmp_path / "two.toml").write_text(two)
    scene = load_scene(tmp_path / "two.toml")
    assert (scene.name, scene.control.v7_m_s, scene.control.dq7_m) == ("two", 0.2, 0.002)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('base = "missing.toml"\n', "no scene file"),
        ("base = 3\n", "expected a scene file name"),
        ('base = "loop.toml"\n', "round in a circle"),
        (f'base = "{PAPER}"\n[control]\nv7_mps = 0.1\n', "unknown key"),
    ],
)
def test_a_bad_base_names_the_file_and_the_key(tmp_path, text, words):
    path = tmp_path / "loop.toml"
    path.write_text(text)
    with pytest.raises(DataFileError) as err:
        load_scene(path)
    assert str(path) in str(err.value) and words in str(err.value)
