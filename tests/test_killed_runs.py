"""A run's main process killed (SIGKILL: nothing of it runs again, as with the kernel's
OOM killer or a crash in compiled code) takes its helpers with it (twin/lineage.py): the
cases' workers side by side, which first end their cases with their records, the
manager of their progress, the q7 planner's process, a study's or a campaign's pool, the
emulated board. Before, each of these lived on: a `twincell run -j 2` SIGKILLed left
three processes for good, and a lockstep run's emulated board went on at SCHED_FIFO
priority 70, beside the next run's loop.

Each helper is found by a mark in its environment (every child inherits it), the host
killed, and each must be gone within a bound."""

from __future__ import annotations

import contextlib
import csv
import os
import select
import signal
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

from scenes import SCENES_DIR

ROOT = Path(__file__).resolve().parents[1]
MARK = "TWINCELL_TEST_LINEAGE"
GONE_S = 30.0  # (a death signal is at once; the bound is the emulator's next look at stdin)


def _marked(mark: str) -> list[int]:
    """The live processes whose environment holds ``MARK=mark`` (zombies are gone)."""
    found = []
    needle = f"{MARK}={mark}".encode()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            if needle not in Path(f"/proc/{entry}/environ").read_bytes().split(b"\0"):
                continue
            state = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:  # (ended meanwhile)
            continue
        if state not in ("Z", "X"):
            found.append(int(entry))
    return found


def _left_after(mark: str, within_s: float = GONE_S) -> list[int]:
    """The marked processes still there after ``within_s`` (none: as soon as none)."""
    end = time.monotonic() + within_s
    while True:
        left = _marked(mark)
        if not left or time.monotonic() > end:
            return left
        time.sleep(0.1)


def _host(code: str, mark: str) -> tuple[subprocess.Popen, list[int]]:
    """A Python process running ``code``, which prints its helpers' pids on one line once
    they run, then waits; it and the pids (bounded: 240 s to start)."""
    env = {**os.environ, MARK: mark}
    script = textwrap.dedent(code) + "\nprint('ready', *pids, flush=True)\nimport time\n"
    script += "time.sleep(600)\n"
    p = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    ready, _, _ = select.select([p.stdout], [], [], 240.0)
    line = p.stdout.readline() if ready else ""
    if not line.startswith("ready"):
        p.kill()
        _, err = p.communicate(timeout=30)
        raise AssertionError(f"the host did not start its helpers: {line!r} {err[-2000:]}")
    return p, [int(x) for x in line.split()[1:]]


def _kill(p: subprocess.Popen) -> None:
    """SIGKILL to the host alone (not its group), and its end reaped."""
    p.send_signal(signal.SIGKILL)
    p.wait(30)
    for f in (p.stdout, p.stderr):
        if f is not None:
            f.close()


def _cleanup(mark: str) -> None:
    for pid in _marked(mark):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def _check_helpers_end_with_host(code: str, what: str) -> None:
    mark = uuid.uuid4().hex
    try:
        p, pids = _host(code, mark)
        assert pids, f"no {what} started"
        assert set(pids) <= set(_marked(mark)), (pids, _marked(mark))
        _kill(p)
        left = _left_after(mark)
        assert not left, f"{what} outlived its host: {left}"
    finally:
        _cleanup(mark)


def test_the_planners_process_ends_with_its_case():
    _check_helpers_end_with_host(
        """
        from twin import initial_config
        from twin.case.q7_planning import CasePlanner
        from twin.files.scene import load_scene
        scene = load_scene("scenes/paper_sim.toml")
        planner = CasePlanner(scene, initial_config(scene), background=True)
        pids = [w.pid for w in planner._pool._processes.values()]
        """,
        "the q7 planner's process",
    )


def test_a_campaigns_pool_ends_with_its_driver():
    _check_helpers_end_with_host(
        """
        from twin.campaigns.executors import local_executor
        pool = local_executor(2)()
        pids = [w.pid for w in pool._processes.values()]
        """,
        "the campaign pool's workers",
    )


def test_the_emulated_board_ends_with_its_host():
    _check_helpers_end_with_host(
        """
        from hardware.conveyor_emulator import ConveyorEmulator
        emu = ConveyorEmulator(realtime=False).start()
        pids = [emu.pid]
        """,
        "the emulated board",
    )


def _rows(path: Path) -> int:
    """The rows of a case's CSV (0: not begun)."""
    if not path.is_file():
        return 0
    with open(path, "rb") as f:
        return max(0, sum(1 for _ in f) - 1)


def test_a_run_side_by_side_killed_leaves_its_cases_records_and_no_process(tmp_path):
    """`twincell run -j 2` (paper_sim on the twin, the cases in two workers) SIGKILLed with
    both cases on their way: the workers end their cases through SIGTERM (their CSVs
    whole, every row complete, more rows than at the kill), then themselves, and the
    manager with them."""
    mark = uuid.uuid4().hex
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(SCENES_DIR / "paper_sim.toml")]
    p = subprocess.Popen(
        [*cmd, "-j", "2", "-o", str(out)],
        cwd=ROOT,
        env={**os.environ, MARK: mark},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    csvs = [out / "held.csv", out / "system.csv"]
    try:
        deadline = time.monotonic() + 300.0
        while min(_rows(c) for c in csvs) < 300:
            assert p.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, "the cases did not begin within 300 s"
            time.sleep(0.05)
        helpers = set(_marked(mark)) - {p.pid}
        assert len(helpers) >= 3, helpers  # (the two workers and the manager, at least)
        at_kill = [_rows(c) for c in csvs]
        p.send_signal(signal.SIGKILL)
        p.wait(30)
        left = _left_after(mark)
        assert not left, f"the run's helpers outlived it: {left}"
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(30)
        _cleanup(mark)
    for path, before in zip(csvs, at_kill, strict=True):
        with open(path, newline="") as f:
            head, *rows = list(csv.reader(f))
        assert len(rows) >= before, path.name
        assert all(len(r) == len(head) for r in rows), f"{path.name}: a row cut short"
