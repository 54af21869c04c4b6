"""The default job: the paper's experimental cell (scenes/rv2fb_cell.toml), its parts
seen by the camera, in the twin. With the conveyor held it must meet what the paper's
experiment met (q4 at its limit twice, q5 through 0, the boundary before the end of the
contour, in that order); with the system it must complete every part's contour with no
event, D2 at most 1.1 mm, and the tool within 0.3 mm of each part's true edge."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

from scenes import SCENES_DIR
from twin.cli import main

from . import contents

SCENE = SCENES_DIR / "rv2fb_cell.toml"


def _q4_episodes(events: list[dict]) -> list[float]:
    """Times q4 reached its limit, one per episode (a return within 2 s is the same)."""
    times = sorted(e["time_s"] for e in events if e["kind"] == "joint_limit" and e["joint"] == 4)
    out: list[float] = []
    for t in times:
        if not out or t - out[-1] > 2.0:
            out.append(t)
    return out


@pytest.fixture(scope="module")
def run(default_job_alone):
    """The whole dynamic run, as `make run` does it, its parts log in its folder (the
    suite's one run of it: conftest.py)."""
    return default_job_alone


def test_held_meets_the_papers_sequence_and_stops_at_the_boundary(run):
    """The layout study's sequence (scenes/studies/rv2fb_cell_layout.toml): q4 at its
    limit on the approach between 2 and 3, more than once (measured 33.2, 40.8, 52.3 s),
    q5 through 0 after them, as the tool comes down onto the contour (53.8 s), and the
    boundary's emergency stop on the contour (68.8 s). The paper had its second q4 limit
    and the wrist's passage on the contour; ours are before it."""
    folder, summary = run
    held = summary["cases"]["held"]
    contour = held["contours"][0]
    s0, s1 = contour["s_m"]
    rows = np.genfromtxt(folder / "held.csv", delimiter=",", names=True)

    def s_at(t: float) -> float:  # the tool's arc length at time t
        return float(np.interp(t, rows["t_s"], rows["s_m"]))

    q4 = _q4_episodes(held["events"])
    assert len(q4) >= 2 and all(s_at(t) < s0 for t in q4)  # on the approach
    wrist = [e["time_s"] for e in held["events"] if e["kind"] == "wrist_singularity"]
    assert wrist and min(wrist) > q4[1] and all(s_at(t) < s0 for t in wrist)
    assert np.nanmin(np.abs(rows["q5_rad"])) < np.radians(1.8)
    boundary = [e["time_s"] for e in held["events"] if e["kind"] == "boundary"]
    assert len(boundary) == 1 and boundary[0] > max(q4 + wrist)
    assert s0 < s_at(boundary[0]) < s1  # before the end of the contour
    assert not held["completed"] and held["stopped_at_s"] == pytest.approx(boundary[0])
    assert held["end"]["on_contour"] == 1
    assert np.nanmax(rows["s_m"]) < s1
    # the tool leaves the path by what q4, stopped at its limit, cannot do: several mm on
    # the approach (measured 33 mm; the paper: 5.5 and 3.8 mm); on the contour, where
    # neither limit falls here, more than the system's tool does (0.40 against 0.26 mm)
    assert held["D_max_mm"] > 5.0
    system = summary["cases"]["system"]
    assert held["D_contour_max_mm"] > system["D_contour_max_mm"]


def test_system_completes_every_part_within_the_papers_deviation(run):
    folder, summary = run
    system = summary["cases"]["system"]
    assert system["completed"] and system["events"] == []
    lo, hi = system["q7_range_m"]
    assert lo >= -0.3 and hi <= 0.4 and hi - lo > 0.1  # the conveyor moved, in its range
    assert [c["part"] for c in system["captures"]] == [1, 2]
    assert [c["part"] for c in system["contours"]] == [1, 2]
    for c in system["contours"]:
        assert c["samples"] > 1000
        assert c["D_contour_max_mm"] <= 0.5  # the paper's D2 is 1.1 mm
    assert system["D_contour_rms_mm"] < 0.1
    # the program device slowed round the tight bends of the paths within a tolerance
    # (the L plate's corners, a few mm/s at 0.5 m/s^2: measured 2.4 at the tightest)
    assert summary["path_accel_m_s2"] == 0.5
    assert 0.0 < system["tool_speed_min_m_s"] < 0.5 * summary["tool_speed_m_s"]


def test_the_tool_against_the_parts_true_edges_has_its_figure_and_budget(run):
    """D_part: the twin's tool against each part's real outline (the scene's), and its
    budget. The vision's share is the contour found against the outline; the path's, the
    spline against the contour found; the tracking's, D. The end-to-end figure is at
    least the largest of the tracking's and no more than their sum, give or take where
    they fall."""
    folder, summary = run
    system = summary["cases"]["system"]
    rows = np.genfromtxt(folder / "system.csv", delimiter=",", names=True)
    on = rows["contour_part"] > 0
    assert np.isfinite(rows["D_part_mm"][on]).all() and np.isnan(rows["D_part_mm"][~on]).all()
    assert system["D_part_max_mm"] == pytest.approx(np.nanmax(rows["D_part_mm"]), abs=1e-3)
    for c in system["contours"]:
        b = c["budget"]
        assert 0.0 < b["vision_mean_mm"] <= b["vision_max_mm"] < 2.0
        assert b["tracking_max_mm"] == pytest.approx(c["D_contour_max_mm"], abs=1e-3)
        assert c["D_part_p95_mm"] <= c["D_part_max_mm"]
        assert c["D_part_max_mm"] <= b["vision_max_mm"] + b["path_max_mm"] + b["tracking_max_mm"]
        assert c["D_part_max_mm"] >= 0.5 * b["path_max_mm"]
        # the path within its tolerance of the contour seen (0.05 mm), checked where the
        # tool was; the end to end figure: the goal 0.3 mm, measured 0.271 and 0.218 mm
        assert b["path_max_mm"] <= 0.05 + 1e-3
        assert c["D_part_max_mm"] <= 0.3


def test_the_run_folder_holds_the_pictures_and_the_report(run):
    folder, summary = run
    assert summary["finished"]
    for name in (
        "held_part1_camera.png",
        "held_part1_camera_overlay.png",
        "system_part1_camera.png",
        "system_part2_camera_overlay.png",
        "report_contour_part1.png",
        "report_contour_part2.png",
    ):
        contents.picture(folder / name)
    rows = np.genfromtxt(folder / "system.csv", delimiter=",", names=True)
    assert set(np.unique(rows["contour_part"])) == {0, 1, 2}
    # the held case never saw the second part: it stopped on the first
    held = np.genfromtxt(folder / "held.csv", delimiter=",", names=True)
    assert set(np.unique(held["contour_part"])) == {0, 1}
    page = (folder / "report.html").read_text()
    assert "D on the contour" in page and page.count("data:image/png") >= 8


def test_the_report_renders_in_a_browser_and_leads_with_the_verdict(run):
    """Debian's chromium, headless, loads report.html from the run folder: every image
    on the page loads (the page's own check marks the count on its body), the verdict
    table comes first, one row per case and part, and each camera thumbnail opens a file
    that is there."""
    import re
    import shutil
    import subprocess

    folder, summary = run
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    assert browser, "chromium is needed (tools/system-packages.txt; make test installs it)"
    page = folder / "report.html"
    dom = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom", page.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    body = re.search(r'<body data-images="(\d+)" data-broken="(\d+)"', dom)
    assert body, dom[:500]
    assert int(body.group(1)) >= 8 and body.group(2) == "0"
    assert dom.index('id="verdict"') < dom.index("The parts and the tool") < dom.index('id="cases"')
    verdict = dom[dom.index('id="verdict"') : dom.index("</table>", dom.index('id="verdict"'))]
    assert verdict.count("<tr>") == 1 + 1 + 2  # the header, held's part 1, system's two
    assert re.search(r"<td>system</td><td>2</td><td><b class=\"(pass|fail)\">", verdict)
    for href in re.findall(r'<a href="([^"]+)" title=', dom):
        assert (folder / href).is_file(), href
    assert not re.search(r"\d\.\d{5,}", verdict)  # numbers rounded to what they mean


def test_each_part_against_its_drawing(run, tmp_path, capsys):
    """The cover and the L plate are checked against their drawings (scenes/parts/*.dxf):
    neither flagged, each with its pose and profile; the tool against the drawing placed
    where the camera saw the part (D_drawing, what a real cell can measure) within 0.05 mm
    of the tool against the part's true edge (D_part, which only the twin knows). A second
    run of the job (kinematic, its paths from the drawings: ``[vision] path_from =
    "drawing"``, the drawings placed where the camera saw the parts, no edge noise, so
    fewer spline pieces within the same tolerance) into the same parts log: four rows, and
    its page."""
    folder, summary = run
    system = summary["cases"]["system"]
    assert "part_mismatch" not in system["events_by_kind"]
    for c in system["captures"]:
        ins = c["inspection"]
        assert ins["verdict"] == "pass" and ins["drawing"]["file"] in ("cover.dxf", "lplate.dxf")
        assert abs(ins["profile_max_mm"]) < 0.5 * ins["tolerance_mm"]
        assert ins["residual_mm"] < 0.15
        assert c["path_from"] == "image"
    for c in system["contours"]:
        assert c["D_drawing_max_mm"] == pytest.approx(c["D_part_max_mm"], abs=0.05)
        assert c["D_drawing_rms_mm"] == pytest.approx(c["D_part_rms_mm"], abs=0.05)
    db = folder / "parts.sqlite"
    scene = tmp_path / "from_drawing.toml"
    scene.write_text(f'base = "{SCENE}"\n[vision]\npath_from = "drawing"\n')
    again = tmp_path / "again"
    assert main(["run", str(scene), "--kinematic", "-o", str(again), "--parts-db", str(db)]) == 0
    drawn = json.loads((again / "summary.json").read_text())["cases"]["system"]
    assert drawn["completed"] and drawn["events"] == []
    seen = {c["part"]: c["spline_pieces"] for c in system["captures"]}
    for c in drawn["captures"]:
        assert c["path_from"] == "drawing" and c["inspection"]["verdict"] == "pass"
    # from the drawing, no edge noise: the cover's arcs in a fraction of the pieces its
    # seen contour needs within the same tolerance (measured 64 against 718); the L
    # plate's straight edges in about as many (76 against 74: seen by a camera that
    # gathers each pixel over its area, they are as straight)
    drawn_pieces = {c["part"]: c["spline_pieces"] for c in drawn["captures"]}
    assert 5 * drawn_pieces[1] < seen[1], (drawn_pieces, seen)
    assert drawn_pieces[2] <= 1.1 * seen[2], (drawn_pieces, seen)
    capsys.readouterr()
    assert main(["parts", str(db)]) == 0
    said = capsys.readouterr().out
    assert "4 parts, 4 in tolerance" in said
    con = sqlite3.connect(db)
    sql = "SELECT run, part, verdict, D_drawing_from, path_from FROM parts ORDER BY id"
    rows = con.execute(sql).fetchall()
    assert [(r[1], r[2]) for r in rows] == [("cover", "pass"), ("lplate", "pass")] * 2
    assert [r[0] for r in rows] == [folder.name] * 2 + ["again"] * 2
    assert [r[3] for r in rows] == ["twin", "twin", None, None]  # (kinematic: no tool)
    assert [r[4] for r in rows] == ["image", "image", "drawing", "drawing"]
    page = (folder / "parts.html").read_text()
    assert page.count("data:image/png") == 2 and "pass rate" in page
