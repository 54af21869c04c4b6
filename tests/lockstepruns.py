"""The system case of a scene on a lockstep plant, logged: for the lockstep tests."""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

from twin.case.loop import initial_config, run_case
from twin.runfolder.layout import CaseLog

from .machine import timing

MACHINE_CAUSES = frozenset({"late", "slow", "stalled"})
"""The causes of the controller's missed communications that are the machine's: the
machine stalled then (hardware.stalls' witness), the command went out late with the
loop's thread not running, or the work filled the period only because the processor ran
slow (hardware.clock); ``overrun`` and ``on_time`` are ours."""

MACHINE_WARNINGS = frozenset({"controller", "q7_board_behind"})
"""The divergence warnings that are the machine's: the controller's missed communications
(each then judged by its cause, MACHINE_CAUSES), and a q7 apart by no more than the twin's
belt travelled while the emulated board's own clock fell behind the PC's (the machine did
not run it: twin.plants.monitor)."""


def run_system(scene, folder: Path, plant, camera: str | None = None):
    """Run the system case on ``plant`` (closed afterwards), logged to
    ``folder/system.csv`` (``camera``: a recording to take the pictures from); the
    result and the CSV's rows. A run the machine's timing stopped (see
    :func:`timing_of_the_stop`) is a :class:`tests.machine.TimingError`."""
    try:
        with CaseLog(folder / "system.csv") as log:
            res = run_case(
                scene, "system", initial_config(scene), log=log, plant=plant, camera=camera
            )
    finally:
        plant.close()
    timing_of_the_stop(plant.stop_reason, plant.miss_periods)
    with (folder / "system.csv").open() as f:
        rows = list(csv.DictReader(f))
    return res, rows


def timing_of_the_stop(stop_reason: str | None, causes: dict[str, int]) -> None:
    """A run that the controller's missed communications stopped, every one of them the
    machine's (:data:`MACHINE_CAUSES`), failed on the machine's timing: a
    :class:`tests.machine.TimingError` (run once more, and said so)."""
    by_controller = bool(stop_reason) and stop_reason.startswith("the controller missed")
    if by_controller and causes and set(causes) <= MACHINE_CAUSES:
        witnessed = causes.get("stalled", 0) * 2 >= sum(causes.values())
        said = f"stopped on the machine's timing: {stop_reason} (by cause {causes})"
        timing(False, said, witnessed)


def assert_ran_to_its_end(plant) -> None:
    """The lockstep plant was not stopped (a stop on the machine's timing is a
    :class:`tests.machine.TimingError` already: :func:`run_system`)."""
    assert plant.stop_reason is None, plant.report()


def assert_nothing_of_ours(plant, joint_warnings_under_deg: float | None = None) -> None:
    """What a fault-free lockstep run must show on a shared virtual machine.

    Its hypervisor now and then takes a virtual CPU away for tens of milliseconds (a
    SCHED_FIFO thread that only reads the clock sees gaps of 30 ms with both cores busy,
    and /proc/stat counts them as stolen): a command then goes out late and the
    controller counts a cycle without one, as a real controller would. What is ours
    must not show: no divergence warning; every communication the controller missed
    was one whose command went out late, or after a cycle whose work filled the period
    only because the processor ran slow (none on its tick: the link and the emulator
    agree on time; none after our work overran); the loop's work fits the period in
    99 cycles of 100 (its CPU time, which leaves out most stolen time, at the
    processor's usual speed: hardware.clock); every reply the
    controller sent arrived; nothing foreign.

    ``joint_warnings_under_deg``: joint-space divergence warnings are let through while
    the joints stay within this (a run that crosses the warning level where the twin's
    drives and the emulated servo are known to lag differently)."""
    rep = plant.report()
    causes = plant.miss_periods
    allowed = set(MACHINE_WARNINGS)
    if joint_warnings_under_deg is not None:
        allowed.add("joints")
        assert math.degrees(rep["max_joint_diff_rad"]) < joint_warnings_under_deg, rep
    kinds = plant.monitor.warnings_by_kind
    assert set(kinds) <= allowed, rep
    others = kinds.get("joints", 0) + kinds.get("q7_board_behind", 0)
    assert plant.warnings - others == sum(causes.values()), rep
    assert "on_time" not in causes, rep
    # a cycle missed because our loop's work overran it is ours (none); one whose command
    # went out late (the thread not running) or whose work the processor slowed is the
    # machine's, let through
    assert set(causes) <= MACHINE_CAUSES, rep
    period_ms = plant.clock.period_s * 1e3
    assert rep["work_at_full_speed_ms"]["p99"] < 0.8 * period_ms, rep
    if plant.link is not None:
        st = plant.link.stats
        assert st.replies == plant.robot.emulator.replied, rep
        assert st.foreign == 0 and st.garbage == 0, rep
    if causes or rep["missed_periods"]:
        print(
            f"fault-free lockstep run: the controller missed {causes} periods' commands; "
            f"{rep['missed_periods']} missed periods; {rep['stolen_ms']} ms stolen",
            file=sys.stderr,
        )
