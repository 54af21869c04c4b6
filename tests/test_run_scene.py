"""The run you call: ``twin.run_scene`` gives the summary ``twincell run`` writes and
prints nothing; a script that calls it without a main guard is told so by the process
the run starts, and the run still ends (it did start the whole run again in there)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from scenes import SCENES_DIR

ROOT = Path(__file__).resolve().parents[1]


def test_run_scene_gives_what_twincell_run_writes(tmp_path, monkeypatch):
    """paper_sim, kinematic, through ``twin.run_scene`` and through ``twincell run``: the
    same summary (but the folder's own names), and nothing printed by the library (the
    ``twincell`` logger as a process has it before any command line put its handler on:
    an earlier test of this worker may have)."""
    import contextlib
    import io
    import logging

    logger = logging.getLogger("twincell")
    monkeypatch.setattr(logger, "handlers", [])
    monkeypatch.setattr(logger, "propagate", True)
    monkeypatch.setattr(logger, "level", logging.NOTSET)

    import twin
    from scenes import SCENES_DIR
    from twin.cli import main

    scene = SCENES_DIR / "paper_sim.toml"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
        called = twin.run_scene(
            scene,
            tmp_path / "called",
            twin.RunOptions(kinematic=True, mcap=False, parts_db=tmp_path / "p.sqlite"),
        )
    assert printed.getvalue() == ""
    argv = ["run", str(scene), "--kinematic", "--no-mcap", "-o", str(tmp_path / "cli")]
    assert main([*argv, "--parts-db", str(tmp_path / "p.sqlite")]) == 0
    written = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert json.loads((tmp_path / "called" / "summary.json").read_text()) == json.loads(
        json.dumps(called)
    )

    def same(summary: dict) -> dict:
        out = json.loads(json.dumps(summary))
        out.pop("real_time_factor", None)
        for case in out["cases"].values():
            case.pop("wall_s", None)
        return out

    assert same(called) == same(written)
    assert called["finished"] and set(called["cases"]) == {"held", "system"}
    assert (tmp_path / "called" / "report.html").is_file()


def test_an_unguarded_script_is_told_and_its_run_ends(tmp_path):
    script = tmp_path / "unguarded.py"
    options = f"twin.RunOptions(kinematic=True, parts_db={str(tmp_path / 'p.sqlite')!r})"
    script.write_text(
        "import twin\n"
        f"s = twin.run_scene({str(SCENES_DIR / 'paper_sim.toml')!r}, {str(tmp_path / 'run')!r}, "
        f"{options})\n"
        "print('finished', s['finished'])\n"
    )
    p = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert p.returncode == 0, p.stderr
    assert "finished True" in p.stdout
    assert 'put the script\'s call under if __name__ == "__main__":' in p.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["cases"]["system"]["recording"]["error"]  # (its recording was the child)
