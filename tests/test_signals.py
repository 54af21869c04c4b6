"""Nothing lost on any signal (twin/signals.py): the default job run as a user runs it
(``twincell run``, its own process), sent SIGTERM, or SIGINT to its process group as a
terminal's Ctrl-C sends it, at seeded random instants (in the imports, the start, the
camera's hand-over, the compiled loop, the recording's write): every case that had
started is in summary.json with its ``end.how`` naming the signal, the exit code says
it, the CSV and the recording read back, and no traceback from any of the run's
processes; the same over the first seconds of a run in lockstep with both emulators.

``TWINCELL_SIGNAL_RUNS=20,6`` runs the issue's full count (20 twin-alone, 6 lockstep;
two at a time, ``-n 2``: 26 passed in 2 min 48 s here); the suite runs 6 and 2 (about a
minute), their instants from the same seeded draw."""

from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenes import SCENES_DIR

from .mcapcheck import read_truncated

ROOT = Path(__file__).resolve().parents[1]
SCENE = SCENES_DIR / "rv2fb_cell.toml"
_TWIN, _LOCKSTEP = (int(x) for x in os.environ.get("TWINCELL_SIGNAL_RUNS", "6,2").split(","))
_HOW = {"SIGTERM": ("terminated", 128 + 15), "SIGINT": ("interrupted", 128 + 2)}


def _draws(n: int, seed: int, lo_s: float, hi_s: float) -> list[tuple[str, str, float]]:
    """``n`` (signal, jobs, instant [s]) drawn with ``seed``: the signals and the -j
    alternating, the instants uniform in [lo_s, hi_s] after the start."""
    rng = random.Random(seed)
    return [
        ("SIGTERM" if k % 2 == 0 else "SIGINT", "1" if k % 4 < 2 else "2", rng.uniform(lo_s, hi_s))
        for k in range(n)
    ]


def _run_and_signal(tmp_path: Path, name: str, at_s: float, extra: list[str]):
    """``twincell run`` of the default job in its own process group, sent ``name`` after
    ``at_s`` (SIGINT to the whole group, as a terminal's Ctrl-C); its exit code, stderr and
    folder."""
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "twin.cli.launch", "run", str(SCENE), "-o", str(out), *extra]
    proc = subprocess.Popen(
        argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    time.sleep(at_s)
    if proc.poll() is None:
        if name == "SIGINT":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"{name} at {at_s:.2f} s: the run did not end within 60 s")
    return proc.returncode, err.decode(errors="replace"), out


def _check_ended(name: str, at_s: float, code: int, err: str, out: Path) -> list[str]:
    """The checks of a run ``name`` ended; returns the cases that had started."""
    how, exit_code = _HOW[name]
    said = f"{name} at {at_s:.2f} s"
    assert "Traceback" not in err, f"{said}:\n{err}"
    summary_file = out / "summary.json"
    if not summary_file.is_file():  # (before the run folder's record began: at the start)
        assert code != 0, said
        return []
    summary = json.loads(summary_file.read_text())
    cases = summary.get("cases", {})
    if cases and all(c["end"]["how"] in ("completed", "stopped") for c in cases.values()):
        assert code == 0, f"{said}: {code}\n{err}"  # (it came after the cases had ended)
        return list(cases)
    assert code == exit_code, f"{said}: exit code {code}\n{err}"
    assert summary["ended"] == how, (said, summary["ended"])
    assert "the run ended early" in err, f"{said}:\n{err}"
    for case in summary.get("run_cases", []):
        if (out / f"{case}.csv").is_file():  # it had started: its record
            assert case in cases, (said, case, list(cases))
            assert cases[case]["end"]["how"] in (how, "completed", "stopped"), (said, cases[case])
            with open(out / f"{case}.csv", newline="") as f:
                rows = list(csv.reader(f))
            assert rows and all(len(r) == len(rows[0]) for r in rows), said
            mcap = out / f"{case}.mcap"
            if mcap.is_file():
                msgs, _ = read_truncated(mcap)
                assert msgs, (said, case)
    return list(cases)


@pytest.mark.parametrize(
    ("name", "jobs", "at_s"),
    _draws(_TWIN, 38, 0.5, 8.0),
    ids=[f"{n}-j{j}-{a:.2f}s" for n, j, a in _draws(_TWIN, 38, 0.5, 8.0)],
)
def test_a_signal_to_the_twin_alone_loses_nothing(tmp_path, name, jobs, at_s):
    code, err, out = _run_and_signal(tmp_path, name, at_s, ["-j", jobs])
    _check_ended(name, at_s, code, err, out)


@pytest.mark.parametrize(
    ("name", "at_s"),
    [(n, a) for n, _, a in _draws(_LOCKSTEP, 39, 3.0, 20.0)],
    ids=[f"{n}-{a:.2f}s" for n, _, a in _draws(_LOCKSTEP, 39, 3.0, 20.0)],
)
def test_a_signal_to_a_lockstep_run_loses_nothing(tmp_path, name, at_s):
    extra = ["--robot", "emulator", "--conveyor", "emulator"]
    code, err, out = _run_and_signal(tmp_path, name, at_s, extra)
    cases = _check_ended(name, at_s, code, err, out)
    if cases:
        lockstep = json.loads((out / "summary.json").read_text())["cases"]["system"]
        stop = lockstep.get("lockstep", {}).get("stop") or {}
        # a stop through the decelerating stop, within the arm's acceleration limit
        assert stop.get("peak_accel_ratio", 0.0) <= 1.0 + 1e-9, stop


def test_sigterm_to_the_robot_alone_12_s_in_keeps_the_case(tmp_path):
    """rv2fb_demo with the emulated robot alone, SIGTERM 12 s after the start (about 8 s
    into the system case): the case is in summary.json, ended ``terminated``, its
    rows on disk, the end packet sent (the run's one line says how it ended)."""
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "twin.cli.launch", "run", str(SCENES_DIR / "rv2fb_demo.toml")]
    argv += ["--robot", "emulator", "-o", str(out)]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(12.0)
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("the run did not end within 60 s of SIGTERM")
    err = err.decode(errors="replace")
    cases = _check_ended("SIGTERM", 12.0, proc.returncode, err, out)
    assert cases == ["system"], cases
    system = json.loads((out / "summary.json").read_text())["cases"]["system"]
    assert system["end"]["how"] == "terminated", system["end"]
    assert system["lockstep"]["stop"]["peak_accel_ratio"] <= 1.0 + 1e-9


_SPAWN_MASK = """
import multiprocessing, signal, sys
sys.path.insert(0, sys.argv[1])
def child(conn):
    conn.send(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))
if __name__ == "__main__":
    from twin.signals import blocked
    ctx = multiprocessing.get_context("spawn")
    ours, theirs = ctx.Pipe()
    proc = ctx.Process(target=child, args=(theirs,))
    with blocked():
        proc.start()
    print(ours.recv())
    proc.join()
"""


def test_the_first_child_spawned_starts_with_the_signals_blocked(tmp_path):
    """A fresh process (no resource tracker yet) spawns its first child inside
    ``blocked()``: the child's interpreter starts with SIGHUP, SIGINT and SIGTERM blocked
    (starting the tracker inside unblocked SIGINT and SIGTERM: a Ctrl-C to the process
    group during the child's site import left a "Fatal Python error" on the terminal)."""
    script = tmp_path / "spawn_mask.py"
    script.write_text(_SPAWN_MASK)
    out = subprocess.run(
        [sys.executable, str(script), str(ROOT)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    mask = json.loads(out.stdout)
    assert {int(signal.SIGHUP), int(signal.SIGINT), int(signal.SIGTERM)} <= set(mask), mask
