"""The system case of a scene on a lockstep plant, logged: for the lockstep tests."""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

from twin.case.loop import initial_config, run_case
from twin.runfolder.layout import CaseLog


def run_system(scene, folder: Path, plant, camera: str | None = None):
    """Run the system case on ``plant`` (closed afterwards), logged to
    ``folder/system.csv`` (``camera``: a recording to take the pictures from); the
    result and the CSV's rows."""
    try:
        with CaseLog(folder / "system.csv") as log:
            res = run_case(
                scene, "system", initial_config(scene), log=log, plant=plant, camera=camera
            )
    finally:
        plant.close()
    with (folder / "system.csv").open() as f:
        rows = list(csv.DictReader(f))
    return res, rows


def assert_nothing_of_ours(plant, joint_warnings_under_deg: float | None = None) -> None:
    """What a fault-free lockstep run must show on a shared virtual machine.

    Its hypervisor now and then takes a virtual CPU away for tens of milliseconds (a
    SCHED_FIFO thread that only reads the clock sees gaps of 30 ms with both cores busy,
    and /proc/stat counts them as stolen): a command then goes out late and the
    controller counts a cycle without one, as a real controller would. What is ours
    must not show: no divergence warning; every communication the controller missed
    was one whose command went out late or after a cycle whose work overran (none on its
    tick: the link and the emulator agree on time); the loop's work fits the period in
    99 cycles of 100 (its CPU time, which leaves out most stolen time); every reply the
    controller sent arrived; nothing foreign.

    ``joint_warnings_under_deg``: joint-space divergence warnings are let through while
    the joints stay within this (a run that crosses the warning level where the twin's
    drives and the emulated servo are known to lag differently)."""
    rep = plant.report()
    causes = plant.miss_periods
    allowed = {"controller"}
    if joint_warnings_under_deg is not None:
        allowed.add("joints")
        assert math.degrees(rep["max_joint_diff_rad"]) < joint_warnings_under_deg, rep
    assert set(plant.monitor.warnings_by_kind) <= allowed, rep
    joints = plant.monitor.warnings_by_kind.get("joints", 0)
    assert plant.warnings - joints == sum(causes.values()), rep
    assert "on_time" not in causes, rep
    # a cycle missed because our loop's work overran it is ours (none); one whose command
    # went out late (the thread not running: the machine's) is let through
    assert "overrun" not in causes, rep
    period_ms = plant.clock.period_s * 1e3
    assert rep["work_cpu_ms"]["p99"] < 0.8 * period_ms, rep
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
