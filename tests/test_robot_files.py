"""Every robot description loads; bad files get messages naming the file and key."""

from __future__ import annotations

import pytest

from scenes import SCENES_DIR
from twin.files.robot import load_robot
from twin.files.toml import DataFileError

ROBOTS = sorted((SCENES_DIR / "robots").glob("*.toml"))


@pytest.mark.parametrize("path", ROBOTS, ids=[p.stem for p in ROBOTS])
def test_every_robot_loads(path):
    robot = load_robot(path)
    assert robot.geometry.reach_m > 0
    assert all(lo < hi for lo, hi in zip(robot.q_min_rad, robot.q_max_rad, strict=True))


GOOD = (SCENES_DIR / "robots" / "paper_sim_arm.toml").read_text()


@pytest.mark.parametrize(
    ("edit", "key", "words"),
    [
        (("L2_m = 0.5", "L2_mm = 500"), "geometry.L2_m", "missing"),
        (("d23_m = 0.0", "d23_m = 0.0\nextra = 1"), "geometry.extra", "unknown key"),
        (("q_min_deg", "q_min"), "limits.q_min", "q_min_deg"),
        (("L1_m = 0.5", 'L1_m = "half"'), "geometry.L1_m", "finite number"),
        (("[speed]", "[speedd]"), "speed", "missing"),
        (("qd_max_deg_s = [458.4, ", "qd_max_deg_s = ["), "speed.qd_max_deg_s", "6 numbers"),
    ],
)
def test_bad_robot_file_names_file_and_key(tmp_path, edit, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(*edit, 1))
    with pytest.raises(DataFileError) as err:
        load_robot(path)
    assert err.value.key == key
    assert str(path) in str(err.value) and words in str(err.value)


def test_not_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = \n")
    with pytest.raises(DataFileError, match="not valid TOML"):
        load_robot(path)
    with pytest.raises(DataFileError, match="cannot read"):
        load_robot(tmp_path / "missing.toml")
