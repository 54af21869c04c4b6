"""``twincell mismatch``: the model-error draws as a user's command, on local workers;
its table does not depend on how many ran at once, and bad input is refused before any
run. paper_sim's system case (dynamic, a second or two a run)."""

from __future__ import annotations

import csv
import json

import pytest

from scenes import SCENES_DIR
from twin.cli import main

SCENE = str(SCENES_DIR / "paper_sim.toml")


def _rows(folder) -> list[dict]:
    with open(folder / "mismatch.csv", newline="") as f:
        return [{k: r[k] for k in ("controller", "seed", "completed", "D_max_mm")} for r in
                csv.DictReader(f)]  # fmt: skip


def test_the_draws_on_two_workers_are_the_draws_on_one(tmp_path, capsys):
    args = ["mismatch", SCENE, "--draws", "2", "--controllers", "pid_dob,computed_torque"]
    assert main([*args, "--workers", "2", "-o", str(tmp_path / "two")]) == 0
    assert main([*args, "--workers", "1", "-o", str(tmp_path / "one")]) == 0
    text = capsys.readouterr().out
    two, one = _rows(tmp_path / "two"), _rows(tmp_path / "one")
    assert two == one and len(one) == 6
    assert [(r["controller"], r["seed"]) for r in one[:4]] == [
        ("pid_dob", ""), ("pid_dob", "1"), ("pid_dob", "2"), ("computed_torque", ""),
    ]  # fmt: skip
    data = json.loads((tmp_path / "one" / "mismatch.json").read_text())
    for name, c in data["controllers"].items():
        values = [float(r["D_max_mm"]) for r in one if r["controller"] == name and r["seed"]]
        assert c["worst"] == max(values) and c["draws"] == 2 and c["not_completed"] == []
        # a draw off the exact model tracks differently from it
        assert all(v != c["exact"] for v in values)
        # and within the paper's D2 with the twin's drives and model error (0.65 mm:
        # measured 0.607 worst for pid_dob, 0.436 for computed_torque)
        assert c["worst"] <= 0.65 and c["exact"] <= 0.65, (name, c)
    assert "pid_dob" in text and "worst/exact" in text and "speed-up" in text
    assert (tmp_path / "one" / "mismatch.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("more", "said"),
    [
        (["--controllers", "pid"], "no controller 'pid'"),
        (["--draws", "0"], "--draws: expected 1 or more"),
        (["--workers", "0"], "--workers: expected 1 or more"),
    ],
)
def test_bad_input_is_refused_before_any_run(tmp_path, capsys, more, said):
    assert main(["mismatch", SCENE, "-o", str(tmp_path / "m"), *more]) == 1
    assert said in capsys.readouterr().err
    assert not (tmp_path / "m").exists()
