"""The contour-tracking report: made at the end of a run, and from an interrupted one."""

from __future__ import annotations

import json
import shutil

from scenes import SCENES_DIR
from twin.cli import main
from twin.report.figures import plot_run


def test_report_of_a_run_and_of_an_interrupted_one(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", str(SCENES_DIR / "paper_sim.toml"), "--kinematic", "-o", str(run)]) == 0
    out = capsys.readouterr().out
    page = (run / "report.html").read_text()
    assert f"report: {run / 'report.html'}" in out
    assert "Contour tracking" in page and page.count("data:image/png;base64,") >= 4
    for name in ("report_path.png", "report_deviation.png", "report_joints.png"):
        assert (run / name).stat().st_size > 10_000

    # Cut the run short: the system case never finished, its log stops half way.
    cut = tmp_path / "cut"
    shutil.copytree(run, cut)
    for p in cut.glob("report*"):
        p.unlink()
    summary = json.loads((cut / "summary.json").read_text())
    summary["finished"] = False
    del summary["cases"]["system"]
    (cut / "summary.json").write_text(json.dumps(summary))
    lines = (cut / "system.csv").read_text().splitlines()
    (cut / "system.csv").write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    assert main(["inspect", str(cut)]) == 0
    page = (cut / "report.html").read_text()
    assert "interrupted" in page and "not run" in page

    # A run that ended before its system case began (its camera refused a picture): the
    # figures drawn, without a legend for what has no lines (warnings are errors here)
    (cut / "system.csv").unlink()
    assert plot_run(cut, (0.8, 0.8, 0.8, 0.7))


def test_inspect_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["inspect", str(tmp_path)]) == 1
    assert "not a run folder" in capsys.readouterr().err
