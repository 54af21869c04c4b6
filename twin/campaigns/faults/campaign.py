"""``twincell faults``: the fault campaign. The scene's system case runs in lockstep with
the emulated robot and conveyor once per fault class and injection point; each run says
whether the fault was caught, how many periods it took to the safe stop, how hard the
stop was, how far the robot and the belt went after the fault, and whether every row of
the run's log up to the stop is on disk.

The injection points come from a kinematic dry run of the same case: on the approach
(the path's first centimetres), on the contour (its middle), and near a q7 switch (the
relay's first move), each a control period of the lockstep run.

The runs are tasks on an executor (:mod:`twin.campaigns.executors`: local processes or a Dask
cluster), each in a process of its own (on a Dask worker, whose tasks run in threads, a
child process: the run's SIGTERM handler and its fault need a main thread). Each run
is in real time, its loop and the board's emulator beside it, so a campaign runs at most
one a core (:func:`realtime_workers`); the table does not depend on how many ran at once.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os
import signal
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from control.kinematics import fk
from twin.campaigns.faults.catalogue import SHORT, Fault, _Injection, _set, _stranger_datagrams
from twin.case.loop import initial_config, run_case
from twin.files.scene import Scene
from twin.plants.devices import open_scene_conveyor, open_scene_robot
from twin.plants.lockstep import LockstepPlant
from twin.runfolder.layout import CaseLog, write_json

__all__ = [
    "ATTEMPTS",
    "FAULTS",
    "SHORT",
    "Fault",
    "FaultRun",
    "fault_task",
    "injection_points",
    "realtime_workers",
    "run_campaign",
]


ATTEMPTS = 3
"""Runs of one fault at one point at most, while something else ends them first (on a
shared virtual machine, a stall of the hypervisor's can make the controller miss ten
communications, which stops the run)."""


FAULTS: tuple[Fault, ...] = (
    Fault("lost_single", "one reply lost", "robot", _set(drop_next=1), "ignored"),
    Fault("lost_burst_10", "ten replies lost in a row", "robot", _set(drop_next=10), "tolerated"),
    Fault("lost_burst_150", "150 replies lost in a row", "robot", _set(drop_next=150)),
    Fault(
        "late_replies",
        "every reply three periods late",
        "robot",
        lambda i: _set(late_s=3 * i.emulator.period_s)(i),
    ),
    Fault("stuck_joint", "J1's feedback stuck", "robot", _set(stuck_joint=0)),
    Fault(
        "feedback_offset",
        "J4's feedback 3 deg off",
        "robot",
        _set(offset_rad=[0.0, 0.0, 0.0, math.radians(3.0), 0.0, 0.0]),
    ),
    Fault("controller_silent", "the controller stops answering", "robot", _set(drop_every=1)),
    Fault(
        "foreign_datagrams",
        "datagrams from another address (packets and garbage)",
        "robot",
        _stranger_datagrams,
        "ignored",
    ),
    Fault("board_reset", "the conveyor board resets", "conveyor", lambda i: i.board.reset_board()),
    Fault(
        "board_unplugged", "the conveyor board is unplugged", "conveyor", lambda i: i.board.unplug()
    ),
    Fault(
        "encoder_errors",
        "a burst of encoder errors (illegal quadrature transitions)",
        "conveyor",
        lambda i: i.board.encoder_errors(),
    ),
    Fault(
        "encoder_cut",
        "the encoder's cable drops (the board's position stands)",
        "conveyor",
        lambda i: i.board.cut_encoder(),
    ),
    Fault("belt_jammed", "the belt is blocked", "conveyor", lambda i: i.board.jam()),
    Fault(
        "silent_host",
        "the host stops sending to the board (its watchdog)",
        "conveyor",
        lambda i: i.plant.conveyor.silence(),
    ),
    Fault(
        "sigterm",
        "the process gets SIGTERM",
        "robot",
        lambda i: os.kill(os.getpid(), signal.SIGTERM),
    ),
)


def injection_points(scene: Scene) -> dict[str, int]:
    """The control periods to inject at, from a kinematic dry run of the system case:
    ``approach`` (2 cm along the path), ``contour`` (the middle of the path's time) and
    ``switch`` (the relay's first move of q7, where it has one)."""
    with tempfile.TemporaryDirectory(prefix="twincell-faults-") as tmp:
        log_path = Path(tmp) / "dry.csv"
        with CaseLog(log_path) as log:
            res = run_case(scene, "system", initial_config(scene), log=log)
        rows = np.genfromtxt(log_path, delimiter=",", names=True)
    points = {
        "approach": int(np.argmax(rows["s_m"] >= 0.02)),
        "contour": res.periods // 2,
    }
    switching = np.flatnonzero(rows["switch"] > 0.5)
    if len(switching):
        points["switch"] = int(switching[0])
    return points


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


def realtime_workers(asked: int | None) -> tuple[int, str]:
    """How many lockstep runs go at once on this machine, and why: one a core (each run
    holds its period in real time, with the board's emulator and the robot's beside its
    loop; two on one core would steal each other's periods, and a late period is a fault
    the campaign did not inject), and one at a time where SCHED_FIFO is refused (at normal
    priority the runs share the cores with everything else)."""
    from hardware.realtime import realtime_refused

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cores = cores or 1
    refused = realtime_refused()
    if refused is not None and (asked is None or asked > 1):
        return 1, (
            f"1{'' if asked is None else f', not {asked}'}: real time is refused here "
            f"({refused}), and runs at normal priority would steal each other's periods"
        )
    if asked is None:
        return cores, f"one a core ({cores}): each run holds its period in real time"
    if asked > cores:
        return cores, (
            f"{cores}, not {asked}: one a core, as each run holds its period in real time "
            "(more would steal each other's periods)"
        )
    return asked, f"{asked} (asked; this machine has {cores} cores)"


def fault_task(task: dict) -> dict:
    """One fault at one point (all its attempts), as an executor's task: ``scene`` (a
    scene file), ``fault``, ``point``, ``period``, ``folder``. Returns the run's record
    with ``wall_s`` and ``worker``. Off a main thread (a Dask worker's), in a child
    process."""
    if threading.current_thread() is not threading.main_thread():
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as one:
            return one.submit(fault_task, task).result()
    from twin.campaigns.executors import worker_id
    from twin.files.scene import load_scene

    t0 = time.monotonic()
    scene = load_scene(Path(task["scene"]))
    fault = {f.name: f for f in FAULTS}[task["fault"]]
    run = _attempts(scene, fault, task["point"], task["period"], Path(task["folder"]))
    return {
        **run.as_dict(),
        "wall_s": round(time.monotonic() - t0, 1),
        "worker": worker_id(),
    }


def _lost(task: dict, why: str) -> dict:
    """A run given up (its worker died every time): not caught, and why."""
    return {
        **FaultRun(task["fault"], task["point"], task["period"], detail=why).as_dict(),
        "wall_s": None,
        "worker": None,
    }


def run_campaign(
    scene: Scene,
    folder: Path,
    faults: tuple[str, ...] | None = None,
    points: tuple[str, ...] | None = None,
    progress: Callable[[str], None] | None = None,
    make_executor=None,
) -> list[FaultRun]:
    """Every fault (or those named) at every injection point (or those named); writes
    ``faults.json`` as runs finish (each run's log in its own folder; the runs in the
    campaign's order, whichever finished first) and returns the runs. ``make_executor``
    (:mod:`twin.campaigns.executors`): where they run (default: one local process, one at a
    time)."""
    from twin.campaigns.executors import TaskRunner, local_executor

    if scene.robot.joint_map is None:
        raise TwincellError(f"{scene.robot.path}: no [controller] table: no robot to fault")
    known = {f.name: f for f in FAULTS}
    chosen = [known[n] for n in faults] if faults else list(FAULTS)
    if scene.axis.kind != "conveyor":
        chosen = [f for f in chosen if f.device != "conveyor"]
    where = injection_points(scene)
    names = [p for p in (points or tuple(where)) if p in where]
    folder.mkdir(parents=True, exist_ok=True)
    summary: dict = {
        "format": "twincell-faults/1",
        "scene": str(scene.path),
        "points": {
            p: {"period": k, "time_s": round(k * scene.control.dt_s, 4)} for p, k in where.items()
        },
        "runs": [],
        "finished": False,
    }
    tasks = [
        {
            "scene": str(Path(scene.path).resolve()),
            "fault": fault.name,
            "point": point,
            "period": where[point],
            "folder": str((folder / f"{fault.name}-{point}").resolve()),
        }
        for fault in chosen
        for point in names
    ]
    order = {(t["fault"], t["point"]): i for i, t in enumerate(tasks)}
    done: list[dict] = []

    def finished(rec: dict) -> None:
        done.append(rec)
        summary["runs"] = sorted(done, key=lambda r: order[(r["fault"], r["point"])])
        write_json(folder / "faults.json", summary)
        if progress is not None:
            progress(f"{len(done)}/{len(tasks)}: {rec['fault']} at {rec['point']}")

    runner = TaskRunner(
        make_executor or local_executor(1), fault_task, lambda t: (t["fault"], t["point"]), _lost
    )
    t0 = time.monotonic()  # (the workers started: the runs' time alone)
    try:
        runner.run(tasks, finished)
    finally:
        runner.close()
    wall = time.monotonic() - t0
    busy = sum(r["wall_s"] or 0.0 for r in done)
    summary["wall_s"] = round(wall, 1)
    summary["speed_up"] = round(busy / wall, 2) if wall > 0 else None
    summary["finished"] = True
    write_json(folder / "faults.json", summary)
    fields = {f.name for f in dataclasses.fields(FaultRun)}
    return [FaultRun(**{k: v for k, v in r.items() if k in fields}) for r in summary["runs"]]
