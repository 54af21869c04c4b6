"""Shared fixtures: the two arms of the paper; the emulated conveyor board."""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import pytest

from control.kinematics import ArmGeometry
from hardware.conveyor import ConveyorLink
from hardware.conveyor_emulator import ConveyorEmulator

# The modules whose tests hold a device's period in real time (lockstep with the emulated
# robot or board): under pytest-xdist (`make test` runs `-n auto --dist loadgroup`) they
# all go to one worker, one after another, while the others take the rest of the suite:
# one real-time test at a time, beside a busy core, as they are written to pass. Pure-CPU
# modules stay out of it (the real-time worker is the suite's critical path); of a module
# with both, the real-time tests alone (REALTIME_TESTS: module, test's name).
REALTIME_MODULES = frozenset(
    {
        "test_check",
        "test_conveyor_board",
        "test_conveyor_motor_rule",
        "test_conveyor_protocol",
        "test_conveyor_safety",
        "test_default_job_synchronized",
        "test_faults",
        "test_lockstep",
        "test_lockstep_conveyor",
        "test_melfa",
    }
)
REALTIME_TESTS = frozenset(
    {
        ("test_camera_replay", "test_a_replayed_recording_drives_the_lockstep_run"),
        ("test_docs", "test_the_check_of_use_3_runs_as_pasted"),
        ("test_q7_plan", "test_a_lockstep_run_s_planning_process_makes_the_twin_s_plan"),
        ("test_recording", "test_on_a_wall_clock_the_loop_never_waits_for_the_recording"),
        ("test_signals", "test_a_signal_to_a_lockstep_run_loses_nothing"),
        ("test_signals", "test_sigterm_to_the_robot_alone_12_s_in_keeps_the_case"),
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        module = getattr(item, "module", None)
        if module is None:
            continue
        name = module.__name__.rsplit(".", 1)[-1]
        test = getattr(item, "originalname", item.name)
        if name in REALTIME_MODULES or (name, test) in REALTIME_TESTS:
            item.add_marker(pytest.mark.xdist_group("realtime"))


@pytest.fixture(autouse=True)
def _the_running_test(request: pytest.FixtureRequest, tmp_path_factory):
    """tests/machine.py's retries: the test to report them on, where fresh folders go."""
    from . import machine

    machine.CURRENT.update(node=request.node, tmp_path_factory=tmp_path_factory)
    yield
    machine.CURRENT.clear()


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    """The real-time checks run once more (tests/machine.py), counted and each named:
    0 on a quiet machine."""
    retries = []
    for reports in terminalreporter.stats.values():
        for r in reports:
            if getattr(r, "when", None) != "call":
                continue
            for key, value in getattr(r, "user_properties", ()):
                if key == "real_time_retry":
                    retries.append((r.nodeid, value))
    own = [r for r in retries if r[0].startswith("tests/test_machine_retries.py")]
    retries = [r for r in retries if r not in own]  # (the rule's own tests retry on purpose)
    terminalreporter.write_sep("=", f"real-time retries: {len(retries)}")
    for nodeid, said in retries:
        terminalreporter.write_line(f"{nodeid}: {said}")
    if own:
        terminalreporter.write_line(
            f"(and {len(own)} by tests/test_machine_retries.py, on purpose)"
        )


PAPER_SIM = ArmGeometry(L1=0.5, L2=0.5, L3=0.5, L4=0.15)
RV2FB = ArmGeometry(L1=0.295, L2=0.23, L3=0.27, L4=0.07, d23=0.05)


@pytest.fixture(params=[PAPER_SIM, RV2FB], ids=["plain", "rv2fb"])
def geom(request: pytest.FixtureRequest) -> ArmGeometry:
    return request.param


@pytest.fixture
def board():
    """The conveyor's firmware on the emulated board, and a link to it (not opened)."""
    from .conveyorboard import DT

    emu = ConveyorEmulator(report_ms=2.0).start()
    link = ConveyorLink(emu.port, period_s=DT)
    yield emu, link
    link.close()
    emu.close()


@pytest.fixture(scope="session")
def default_job_alone(tmp_path_factory) -> tuple[Path, dict]:
    """The default job (scenes/rv2fb_cell.toml) run on the twin alone, as `make run` does
    it, into a folder with its own parts log: its folder and summary. Run once for the
    whole suite: under pytest-xdist the worker that asks first runs it (33 s), the other
    waits for it and reads the same folder (the synchronized test asks for it after its
    lockstep run, so that the real-time worker, the suite's critical path, seldom runs
    it). A failed run fails every test that asks for it."""
    from scenes import SCENES_DIR
    from twin.cli import main

    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    folder, said = shared / "default_job_alone", shared / "default_job_alone.said"
    with open(shared / "default_job_alone.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # (released when the file closes)
        if not said.exists():
            folder.mkdir()
            argv = ["run", str(SCENES_DIR / "rv2fb_cell.toml"), "-o", str(folder)]
            try:
                code = main([*argv, "--parts-db", str(folder / "parts.sqlite")])
            except BaseException as e:
                said.write_text(f"raised {e!r}")
                raise
            said.write_text(f"exit {code}")
    assert said.read_text() == "exit 0", f"the default job on the twin alone: {said.read_text()}"
    return folder, json.loads((folder / "summary.json").read_text())
