"""The campaigns' runner (twin.campaigns.executors) on a real pool of spawned processes: a task
whose worker is SIGKILLed is run again, at most RETRIES times; a task that raises is
given up at once with what it raised; results come back by task, whichever ends first."""

from __future__ import annotations

import os
import signal
from pathlib import Path

from twin.campaigns.executors import RETRIES, TaskRunner, local_executor


def square_or_die(task: dict) -> dict:
    """A task: its number squared; with ``die``, its process SIGKILLs itself the first
    ``die`` times (counted in files), or with ``raise``, it raises."""
    if task.get("raise"):
        raise ValueError(f"no square for {task['n']}")
    marks = Path(task["dir"]) / f"tries{task['n']}"
    marks.mkdir(exist_ok=True)
    tries = len(list(marks.iterdir()))
    (marks / str(tries)).touch()
    if tries < task.get("die", 0):
        os.kill(os.getpid(), signal.SIGKILL)
    return {"n": task["n"], "value": task["n"] ** 2, "tries": tries + 1}


def _lost(task: dict, why: str) -> dict:
    return {"n": task["n"], "lost": why}


def test_a_killed_worker_s_task_runs_again_and_a_raising_one_does_not(tmp_path):
    tasks = [
        {"n": 1, "dir": str(tmp_path)},
        {"n": 2, "dir": str(tmp_path), "die": 1},  # killed once: run again, then fine
        {"n": 3, "dir": str(tmp_path), "die": 99},  # killed every time: lost
        {"n": 4, "dir": str(tmp_path), "raise": True},
        {"n": 5, "dir": str(tmp_path)},
    ]
    done = []
    runner = TaskRunner(local_executor(2), square_or_die, lambda t: t["n"], _lost)
    try:
        out = runner.run(tasks, done.append)
    finally:
        runner.close()
    assert sorted(out) == [1, 2, 3, 4, 5] and len(done) == 5
    assert out[1]["value"] == 1 and out[5]["value"] == 25
    assert out[2]["value"] == 4 and out[2]["tries"] == 2
    # a local pool breaks whole when one process dies, failing all its tasks: they are
    # run again one at a time, and only a death alone counts (one in the pool, if it
    # began there before the pool broke, did not): 1 + RETRIES runs alone, then lost;
    # the others' results unharmed
    assert f"its worker died {RETRIES + 1} times" in out[3]["lost"]
    assert len(list((tmp_path / "tries3").iterdir())) in (RETRIES + 1, RETRIES + 2)
    assert out[4]["lost"] == "it raised ValueError: no square for 4"
    assert not (tmp_path / "tries4").exists()  # (raised before it counted: run once)
