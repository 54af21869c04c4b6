"""One faulted run: the scene's system case in lockstep with the emulated devices, the
fault injected at its period, and what it measured (caught or not, the periods it took,
the stop's deceleration), tried again where the machine, not the fault, spoiled it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from control.kinematics import fk
from twin import initial_config, run_case
from twin.campaigns.faults.catalogue import Fault, _Injection
from twin.files.scene import Scene
from twin.plants.devices import open_scene_conveyor, open_scene_robot
from twin.plants.lockstep import LockstepPlant
from twin.runfolder.layout import CaseLog

__all__ = ["ATTEMPTS", "FaultRun"]


ATTEMPTS = 3
"""Runs of one fault at one point at most, while something else ends them first (on a
shared virtual machine, a stall of the hypervisor's can make the controller miss ten
communications, which stops the run)."""


@dataclass
class FaultRun:
    """One run of the campaign."""

    fault: str
    point: str
    period: int
    caught: bool = False
    detail: str = ""
    periods_to_stop: int | None = None
    stop: dict | None = None
    robot_travel_mm: float | None = None
    belt_travel_mm: float | None = None
    rows_on_disk: bool = False
    completed: bool = False
    link: dict = field(default_factory=dict)
    injected: bool = False
    machine_stop: bool = False  # ended by the controller's missed communications
    pre_empted: list[str] = field(default_factory=list)  # earlier attempts' ends

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class _Injector:
    """Wraps the lockstep plant: counts its periods and injects the fault at one."""

    def __init__(self, plant: LockstepPlant, fault: Fault, period: int) -> None:
        self.plant, self.fault, self.period = plant, fault, period
        self.k = 0
        self.robot_q_at: list[float] | None = None
        self.belt_at: float | None = None
        self.injected_at_s: float | None = None

    def __getattr__(self, name: str):  # the rest of the Plant protocol, as the plant's
        return getattr(self.plant, name)

    def actuate(self, q_ref, q7_ref_m: float, q7_vel_m_s: float) -> None:
        if self.k == self.period:
            p = self.plant
            self.robot_q_at = list(p._robot_q) if p._robot_q is not None else None
            truth = p.conveyor_device.emulator.truth() if p.conveyor_device else None
            self.belt_at = truth.x_m if truth is not None else None
            self.injected_at_s = self.k * p.scene.control.dt_s
            self.fault.inject(_Injection(p))
        self.k += 1
        self.plant.actuate(q_ref, q7_ref_m, q7_vel_m_s)


def _one(scene: Scene, fault: Fault, point: str, period: int, folder: Path) -> FaultRun:
    """One run with one fault; its record."""
    folder.mkdir(parents=True, exist_ok=True)
    out = FaultRun(fault.name, point, period)
    robot = open_scene_robot(scene, "emulator")
    conveyor = None
    try:
        if scene.axis.kind == "conveyor":
            conveyor = open_scene_conveyor(scene, "emulator")
    except BaseException:
        robot.close()
        raise
    plant = LockstepPlant(scene, robot, conveyor)
    inj = _Injector(plant, fault, period)
    events = folder / "events.jsonl"
    events.write_text("", encoding="utf-8")
    res = None
    try:
        with CaseLog(folder / "system.csv") as log:
            try:
                res = run_case(scene, "system", initial_config(scene), log, events, plant=inj)
            except TwincellError as e:  # SIGTERM's, or a device's at the start
                out.detail = f"{type(e).__name__}: {e}"
        truth = conveyor.emulator.truth() if conveyor is not None else None
        _measure(out, plant, inj, res, truth, folder)
    finally:
        plant.close()
    return out


def _attempts(scene: Scene, fault: Fault, point: str, period: int, folder: Path) -> FaultRun:
    """One fault at one point, run again (up to :data:`ATTEMPTS` times in all) when
    something else ended the run: before the fault went in, or by the controller's missed
    communications (no fault of the campaign makes them: on this kind of machine they
    are its stalls, ``faults.json`` gives each run's by cause). Such a run says nothing
    of the fault. Each such end is kept in the record (``pre_empted``); a run that never
    reached its injection point counts as not caught."""
    earlier: list[str] = []
    while True:
        run = _one(scene, fault, point, period, folder)
        run.pre_empted = earlier
        if (run.injected and not run.machine_stop) or len(earlier) + 1 >= ATTEMPTS:
            return run
        earlier = [*earlier, run.detail]


def _measure(out: FaultRun, plant: LockstepPlant, inj: _Injector, res, truth, folder: Path):
    """The run's figures into ``out``."""
    dt = plant.scene.control.dt_s
    stop = plant.stop or {}
    out.stop = stop or None
    out.completed = bool(res is not None and res.completed)
    stops = [e for e in (res.events if res is not None else []) if e.kind == "safe_stop"]
    out.injected = inj.injected_at_s is not None
    if inj.injected_at_s is None:
        why = stops[0].detail if stops else out.detail
        out.detail = "the run ended before the injection point" + (f": {why}" if why else "")
    elif stops:
        out.detail = stops[0].detail
        out.periods_to_stop = round((stops[0].time_s - inj.injected_at_s) / dt)
    elif "SIGTERM" in out.detail:
        out.periods_to_stop = max(inj.k - 1 - inj.period, 0)
    caught_stop = bool(stops) or "SIGTERM" in out.detail
    if plant.robot is not None and plant.robot.emulator.alarm is not None:
        out.detail += f"; the controller alarmed: {plant.robot.emulator.alarm}"
        caught_stop = False
    stopped = caught_stop and plant.stop is not None
    went_on = out.completed and not stops
    wanted = {"stop": stopped, "ignored": went_on, "tolerated": stopped or went_on}[
        inj.fault.expect
    ]
    out.caught = bool(wanted and inj.injected_at_s is not None)
    geom = plant.scene.robot.geometry
    if inj.robot_q_at is not None and plant._robot_q is not None:
        moved = fk(geom, plant._robot_q).r - fk(geom, inj.robot_q_at).r
        out.robot_travel_mm = round(float(np.linalg.norm(moved)) * 1000.0, 3)
    if inj.belt_at is not None and truth is not None:
        out.belt_travel_mm = round(abs(truth.x_m - inj.belt_at) * 1000.0, 3)
    lines = (folder / "system.csv").read_text(encoding="utf-8").count("\n") - 1
    out.rows_on_disk = res is None and lines > 0 or res is not None and lines == res.periods
    if plant.link is not None:
        st = plant.link.stats
        out.link = {
            "lost": st.lost,
            "late": st.late,
            "foreign": st.foreign,
            "garbage": st.garbage,
            "controller_miss_periods": dict(plant.miss_periods),
        }
        # no fault of the campaign makes the controller miss a communication (they
        # touch replies, feedback and the board, never when the PC sends)
        out.machine_stop = bool(
            plant.stop_reason and plant.stop_reason.startswith("the controller missed")
        )
