"""Parts checked against their drawings in runs: a part that does not match its drawing
(2 % larger, a 1 mm notch, mirrored) is flagged ``part_mismatch`` and left, unless it
says ``on_mismatch = "run"``; ``path_from = "drawing"`` runs the drawing's outline placed
where the camera saw the part; the parts log keeps a row per part."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from scenes import SCENES_DIR
from twin.cli import main
from twin.files.part import load_part
from twin.files.scene import load_scene

from . import contents

ROOT = Path(__file__).resolve().parents[1]
BASE = SCENES_DIR / "rv2fb_cell.toml"
COVER_DXF = SCENES_DIR / "parts" / "cover.dxf"
LPLATE_DXF = SCENES_DIR / "parts" / "lplate.dxf"
PLACE = "position_m = [-0.186062, 0.344158, -0.0135]\nyaw_deg = 19.2106"  # the cover's


def _part_file(folder, name: str, outline_mm: np.ndarray, thickness_m: float) -> str:
    rows = ",\n".join(f"  [{x:.6f}, {y:.6f}]" for x, y in outline_mm)
    path = folder / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\ndescription = "a wrong part"\nthickness_m = {thickness_m}\n'
        f"outline_mm = [\n{rows}\n]\n"
    )
    return str(path)


def _notch(outline_mm: np.ndarray) -> np.ndarray:
    """A 1 mm deep, 4 mm wide notch in the cover's bottom edge (y = -57.51 mm)."""
    bottom = outline_mm[:, 1].min()
    pts = [p for p in outline_mm.tolist()]
    i = next(k for k in range(len(pts)) if pts[k][1] == bottom and pts[k + 1][1] == bottom)
    notch = [[-2.0, bottom], [-2.0, bottom + 1.0], [2.0, bottom + 1.0], [2.0, bottom]]
    return np.array(pts[: i + 1] + notch + pts[i + 1 :])


@pytest.fixture(scope="module")
def wrong_parts(tmp_path_factory):
    """A kinematic run of the default job with three wrong parts under the camera, one
    after another: the cover 2 % larger (left), the L plate mirrored (left: the scene's
    return to point 1 after it, where the tool already is, joins as nothing) and the
    cover with a notch (run all the same: on_mismatch = run)."""
    folder = tmp_path_factory.mktemp("wrong_parts")
    cover = load_part(SCENES_DIR / "parts" / "cover.toml").outline_m * 1000.0
    lplate = load_part(SCENES_DIR / "parts" / "lplate.toml").outline_m * 1000.0
    big = _part_file(folder, "cover_big", cover * 1.02, 0.006)
    notched = _part_file(folder, "cover_notched", _notch(cover), 0.006)
    mirrored = _part_file(folder, "lplate_mirrored", lplate * [-1.0, 1.0], 0.008)
    scene = folder / "wrong.toml"
    scene.write_text(
        f'base = "{BASE}"\nname = "wrong_parts"\n'
        f'[[part]]\nfile = "{big}"\ndrawing = "{COVER_DXF}"\n{PLACE}\narrive_s = 0.0\n'
        f'[[part]]\nfile = "{mirrored}"\ndrawing = "{LPLATE_DXF}"\n{PLACE}\n'
        "arrive_s = 100.0\ntilt_deg = 12.766\nb_azimuth_deg = 0.0\n"
        f'[[part]]\nfile = "{notched}"\ndrawing = "{COVER_DXF}"\n{PLACE}\narrive_s = 200.0\n'
        'on_mismatch = "run"\n'
    )
    out = folder / "run"
    db = folder / "parts.sqlite"
    assert main(["run", str(scene), "--kinematic", "-o", str(out), "--parts-db", str(db)]) == 0
    return out, json.loads((out / "summary.json").read_text()), db


def test_wrong_parts_are_flagged_and_left(wrong_parts):
    out, summary, _ = wrong_parts
    system = summary["cases"]["system"]
    assert system["completed"]
    flagged = [e for e in system["events"] if e["kind"] == "part_mismatch"]
    assert [e["detail"].split(" (")[0] for e in flagged] == ["part 1", "part 2", "part 3"]
    assert "left, not run" in flagged[0]["detail"] and "left, not run" in flagged[1]["detail"]
    assert "run all the same" in flagged[2]["detail"]
    # only the part that said so was run
    assert [c["part"] for c in system["contours"]] == [3]
    ins = {c["part"]: c["inspection"] for c in system["captures"]}
    assert set(ins) == {1, 2, 3} and all(v["verdict"] == "fail" for v in ins.values())
    assert ins[1]["profile_max_mm"] > 1.0  # 2 % of 117 mm: over a millimetre out
    assert abs(ins[2]["profile_max_mm"]) > 5.0  # the mirrored L
    assert ins[3]["profile_max_mm"] == pytest.approx(-1.0, abs=0.3)  # the notch
    assert ins[3]["at_xy_mm"][1] == pytest.approx(-57.51, abs=0.5)  # on the bottom edge
    for n in (1, 2, 3):
        columns = ("s_mm", "deviation_mm", "of")
        profile = contents.table(out / f"system_part{n}_profile.csv", columns)
        assert {r["of"] for r in profile} == {"drawing", "seen"}


def test_the_parts_log_has_every_inspected_part_of_the_system_case(wrong_parts):
    _, _, db = wrong_parts
    con = sqlite3.connect(db)
    sql = "SELECT part_no, verdict, ran, contour_done FROM parts ORDER BY id"
    rows = con.execute(sql).fetchall()
    assert rows == [(1, "fail", 0, 0), (2, "fail", 0, 0), (3, "fail", 1, 1)]
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_scene_part_may_be_its_drawing_and_a_changed_drawing_is_noticed(tmp_path):
    text = (
        f'base = "{BASE}"\n[[part]]\ndrawing = "{COVER_DXF}"\nthickness_m = 0.006\n{PLACE}\n'
        'profile_tolerance_mm = 0.8\nprofile_mode = "located"\n'
    )
    (tmp_path / "s.toml").write_text(text)
    scene = load_scene(tmp_path / "s.toml")
    part = scene.parts[0]
    assert part.part.name == "cover" and part.check.tolerance_m == pytest.approx(0.8e-3)
    assert part.check.mode == "located" and len(part.part.outline_m) > 100
    # a part file imported from a drawing that has changed since
    dxf = tmp_path / "c.dxf"
    dxf.write_bytes(COVER_DXF.read_bytes())
    assert main(["part", "import", str(dxf), "--thickness-mm", "6"]) == 0
    (tmp_path / "t.toml").write_text(
        f'base = "{BASE}"\n[[part]]\nfile = "{tmp_path / "c.toml"}"\n{PLACE}\n'
    )
    assert load_scene(tmp_path / "t.toml").parts[0].check is not None
    dxf.write_bytes(COVER_DXF.read_bytes().replace(b"OUTLINE", b"OUTLINX"))
    with pytest.raises(Exception, match="has changed since"):
        load_scene(tmp_path / "t.toml")
    (tmp_path / "u.toml").write_text(
        f'base = "{BASE}"\n[vision]\npath_from = "drawing"\n[[part]]\n'
        f'file = "{SCENES_DIR / "parts" / "bracket.toml"}"\n{PLACE}\n'
    )
    with pytest.raises(Exception, match="part.0. .bracket. has no drawing"):
        load_scene(tmp_path / "u.toml")


def test_a_run_killed_after_its_first_part_leaves_that_row_and_a_readable_log(tmp_path):
    """SIGKILL once the first part's row is in: the database opens, is whole, and holds
    that row (written in its own transaction, WAL)."""
    db = tmp_path / "parts.sqlite"
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(BASE), "--kinematic"]
    cmd += ["-o", str(tmp_path / "run"), "--parts-db", str(db)]
    err = tmp_path / "stderr.txt"
    with open(err, "wb") as err_file:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err_file)
    try:
        deadline = time.monotonic() + 300.0
        rows = 0
        while time.monotonic() < deadline and proc.poll() is None and rows == 0:
            time.sleep(0.05)
            if db.is_file():
                try:
                    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
                    rows = con.execute("SELECT count(*) FROM parts").fetchone()[0]
                    con.close()
                except sqlite3.OperationalError:  # (made, not yet its table)
                    rows = 0
        assert rows == 1, err.read_text()
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(30)
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert con.execute("SELECT part, verdict FROM parts").fetchall() == [("cover", "pass")]


def test_plan_drawing_inspects_the_pictures_as_a_run_does(tmp_path, capsys):
    """`twincell plan IMAGE --drawing`: the default job's cover seen by the twin's camera
    passes its drawing; the same cover 2 % larger fails it (exit 4), its profile over a
    millimetre out; the inspection in the path file, the profile beside it; a part with
    no drawing is one clear error."""
    import cv2

    from twin.sim.cell import Cell

    from .recordings import Q_AWAY

    cover = load_part(SCENES_DIR / "parts" / "cover.toml").outline_m * 1000.0
    big = _part_file(tmp_path, "cover_big", cover * 1.02, 0.006)
    wrong = tmp_path / "big.toml"
    wrong.write_text(f'base = "{BASE}"\n[[part]]\nfile = "{big}"\n{PLACE}\n')
    pictures = {}
    for name, path in (("good", BASE), ("big", wrong)):
        scene = load_scene(path)
        with Cell(scene, scene.twin) as cell:
            cell.show_part(0, 0.0)
            cell.reset(Q_AWAY, 0.0)
            pictures[name] = tmp_path / f"{name}.png"
            cv2.imwrite(str(pictures[name]), cell.render()[:, :, ::-1])
    said = {}
    for name, code in (("good", 0), ("big", 4)):
        out = tmp_path / f"{name}.path.json"
        argv = ["plan", str(pictures[name]), "--scene", str(BASE), "--drawing", "-o", str(out)]
        assert main(argv) == code
        said[name] = capsys.readouterr().out
        ins = json.loads(out.read_text())["inspection"]
        assert ins["drawing"]["file"] == "cover.dxf"
        rows = contents.table(tmp_path / f"{name}.profile.csv", ("s_mm", "deviation_mm", "of"))
        assert len(rows) > 100
        if name == "good":
            assert ins["verdict"] == "pass" and abs(ins["profile_max_mm"]) < 0.25, ins
        else:
            assert ins["verdict"] == "fail" and ins["profile_max_mm"] > 1.0, ins
    assert "against cover.dxf: pass" in said["good"] and "against cover.dxf: fail" in said["big"]
    bare = tmp_path / "bare.toml"
    bracket = SCENES_DIR / "parts" / "bracket.toml"
    bare.write_text(f'base = "{BASE}"\n[[part]]\nfile = "{bracket}"\n{PLACE}\n')
    argv = ["plan", str(pictures["good"]), "--scene", str(bare), "--drawing", "-o", str(bare)]
    assert main(argv) == 1
    assert "part 1 has no drawing" in capsys.readouterr().err
