"""A part's holes against its drawing's, end to end: a plate drawn with two holes (DXF,
imported with `twincell part import`), pictured by the default job's camera in the twin;
the plate made from its drawing passes, holes and all; the same plate with one hole moved
1 mm and the other missing is flagged with where (`twincell plan --drawing`), and the
parts log (`twincell parts`) shows the holes of each."""

from __future__ import annotations

import json
import re

import cv2
import ezdxf
import numpy as np
import pytest

from scenes import SCENES_DIR
from twin.camera.capture import Capture
from twin.cli import main
from twin.files.part import load_part
from twin.files.scene import load_scene
from twin.partslog import PartsLog
from twin.sim.cell import Cell

from .recordings import Q_AWAY

BASE = SCENES_DIR / "rv2fb_cell.toml"
PLACE = "position_m = [-0.186062, 0.344158, -0.0135]\nyaw_deg = 19.2106"  # the cover's
HOLES_MM = (((-28.0, 12.0), 6.0), ((30.0, -14.0), 4.5))  # (centre, radius) of each


def _plate_dxf(path) -> None:
    """A 110 x 80 mm plate, its corners rounded 8 mm, with the two holes."""
    doc = ezdxf.new(units=4)  # (millimetres)
    msp = doc.modelspace()
    w, h, r, bulge = 55.0, 40.0, 8.0, 0.41421356  # (a quarter circle's bulge: tan 22.5 deg)
    corners = [
        (-w + r, -h, bulge * 0),
        (w - r, -h, bulge),
        (w, -h + r, 0.0),
        (w, h - r, bulge),
        (w - r, h, 0.0),
        (-w + r, h, bulge),
        (-w, h - r, 0.0),
        (-w, -h + r, bulge),
    ]
    msp.add_lwpolyline([(x, y, 0, 0, b) for x, y, b in corners], format="xyseb", close=True)
    for centre, radius in HOLES_MM:
        msp.add_circle(centre, radius)
    doc.saveas(path)


def _rows(points_mm: np.ndarray) -> str:
    return ",\n".join(f"  [{x:.6f}, {y:.6f}]" for x, y in points_mm)


@pytest.fixture(scope="module")
def plates(tmp_path_factory):
    """The drawing, the right plate (imported from it) and the wrong one (hole 1 moved
    +1 mm in x, hole 2 left out), a scene placing each where the default job's cover
    lies, and each one's picture from the twin's camera."""
    folder = tmp_path_factory.mktemp("holes")
    dxf = folder / "plate.dxf"
    _plate_dxf(dxf)
    assert main(["part", "import", str(dxf), "--thickness-mm", "6"]) == 0
    good = load_part(folder / "plate.toml")
    assert len(good.holes_m) == 2
    moved = good.holes_m[0] * 1000.0 + (1.0, 0.0)
    (folder / "wrong.toml").write_text(
        'name = "plate_wrong"\ndescription = "hole 1 moved 1 mm, hole 2 missing"\n'
        f"thickness_m = 0.006\noutline_mm = [\n{_rows(good.outline_m * 1000.0)}\n]\n"
        f"holes_mm = [[\n{_rows(moved)}\n]]\n"
    )
    scene_file = folder / "scene.toml"
    scene_file.write_text(
        f'base = "{BASE}"\nname = "holes"\n'
        f'[[part]]\nfile = "{folder / "plate.toml"}"\n{PLACE}\narrive_s = 0.0\n'
        f'[[part]]\nfile = "{folder / "wrong.toml"}"\ndrawing = "{dxf}"\n{PLACE}\n'
        "arrive_s = 100.0\n"
    )
    scene = load_scene(scene_file)
    pictures = []
    with Cell(scene, scene.twin) as cell:
        for k in range(2):
            cell.show_part(k, 0.0)
            cell.reset(Q_AWAY, 0.0)
            pictures.append(cell.render()[:, :, ::-1].copy())
    return folder, scene, pictures


def test_the_right_plate_passes_and_the_wrong_one_is_flagged_with_where(plates, capsys):
    folder, scene, pictures = plates
    said, ins = {}, {}
    for k, code in ((1, 0), (2, 4)):
        image = folder / f"part{k}.png"
        cv2.imwrite(str(image), pictures[k - 1])
        out = folder / f"part{k}.path.json"
        argv = ["plan", str(image), "--scene", str(scene.path), "--part", str(k), "--drawing"]
        assert main([*argv, "-o", str(out)]) == code
        said[k] = capsys.readouterr().out
        ins[k] = json.loads(out.read_text())["inspection"]
    # the right plate: both holes found where the drawing has them, in tolerance
    holes = ins[1]["holes"]
    assert ins[1]["verdict"] == "pass" and ins[1]["findings"] == [], ins[1]
    assert [h["found"] for h in holes] == [True, True]
    for h, (centre, radius) in zip(holes, HOLES_MM, strict=True):
        assert h["centre_mm"] == pytest.approx(centre, abs=1e-3)
        assert h["size_mm"] == pytest.approx(2 * radius, abs=0.01)
        assert np.hypot(*h["offset_mm"]) < 0.1, h  # (the camera's: 0.3 mm a pixel)
        assert abs(h["profile_max_mm"]) < 0.25, h
    assert "holes 2 of 2 found" in said[1]
    # the wrong one: hole 1 seen 1 mm along x, hole 2 missing; its outline as good
    one, two = ins[2]["holes"]
    assert ins[2]["verdict"] == "fail" and abs(ins[2]["profile_max_mm"]) < 0.25
    assert one["found"] and one["offset_mm"] == pytest.approx([1.0, 0.0], abs=0.1)
    assert one["profile_max_mm"] == pytest.approx(-1.0, abs=0.15)  # (the far side: no metal)
    assert one["verdict"] == "fail" and not two["found"] and two["verdict"] == "fail"
    assert ins[2]["extra_holes_mm"] == []
    assert "hole 2 (at 30.00, -14.00 mm, 9.00 mm across): missing" in said[2]
    # the profile file has each hole's rows, and the report's figure a panel of them
    from twin.report.drawings import _profile_figure, _read_profile

    data = _read_profile(folder / "part1.profile.csv")
    assert {"outline", "hole1", "hole2"} == set(data["loop"])
    fig = _profile_figure(data, ins[1], ins[1]["holes"])
    lines = fig.axes[1].get_lines()
    assert [len(ln.get_xdata()) > 50 for ln in lines[:2]] == [True, True], lines
    assert "hole 2 (9.0 mm)" in fig.axes[1].get_legend().get_texts()[1].get_text()
    moved = re.search(
        r"hole 1 \(at -28.00, 12.00 mm, 12.00 mm across\): seen ([0-9.]+) mm off", said[2]
    )
    assert moved and float(moved.group(1)) == pytest.approx(1.0, abs=0.1), said[2]


def test_the_parts_log_shows_each_parts_holes(plates, capsys):
    """Each plate's capture (the run's own: vision, camera, inspection) into the parts
    log, and `twincell parts` prints its holes."""
    folder, scene, pictures = plates
    db = folder / "parts.sqlite"
    log = PartsLog(db, "holes_run", "system")
    try:
        for k in range(2):
            shot = Capture(scene, k).take(pictures[k], 1.0, 0.0, None, "system")
            assert len(shot.holes_m) == 2 - k
            log.part(shot, None, contour_done=False)
    finally:
        log.close()
    assert main(["parts", str(db), "-o", str(folder / "parts.html")]) == 0
    out = capsys.readouterr().out
    right, wrong = (line for line in out.splitlines() if "holes_run" in line)
    assert " 2/2 " in right and " pass " in right
    assert " 1/2 " in wrong and " fail " in wrong and "missing" in wrong
    page = (folder / "parts.html").read_text()
    assert "holes found" in page and "hole 2 (at 30.00, -14.00 mm, 9.00 mm across): missing" in page


def test_a_parts_log_from_before_the_holes_gains_their_columns(plates, tmp_path):
    """A log made with the columns of before (no holes) opens, gets the new columns
    (empty in its old rows) and takes a new part's row."""
    import sqlite3

    from twin.partslog.db import COLUMNS

    db = tmp_path / "old.sqlite"
    old = [c for c in COLUMNS if c[0] not in ("holes", "holes_found", "holes_worst_mm", "findings")]
    con = sqlite3.connect(db)
    con.execute(
        "CREATE TABLE parts (id INTEGER PRIMARY KEY AUTOINCREMENT, "
        + ", ".join(f"{n} {k}" for n, k in old)
        + ")"
    )
    con.execute("INSERT INTO parts (run, part, verdict) VALUES ('before', 'cover', 'pass')")
    con.commit()
    con.close()
    _, scene, pictures = plates
    log = PartsLog(db, "after", "system")
    try:
        log.part(Capture(scene, 1).take(pictures[1], 1.0, 0.0, None, "system"), None, False)
    finally:
        log.close()
    con = sqlite3.connect(db)
    rows = con.execute("SELECT run, holes, holes_found FROM parts ORDER BY id").fetchall()
    assert rows == [("before", None, None), ("after", 2, 1)]
