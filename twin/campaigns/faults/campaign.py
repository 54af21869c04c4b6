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
one per two cores (:func:`realtime_workers`); the table does not depend on how many ran at
once.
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
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from twin import initial_config, run_case
from twin.campaigns.faults.catalogue import SHORT, Fault, _set, _stranger_datagrams
from twin.campaigns.faults.one_run import ATTEMPTS, FaultRun, _attempts
from twin.files.scene import Scene
from twin.lineage import end_with_parent
from twin.runfolder.layout import CaseLog, write_json

__all__ = [
    "ATTEMPTS",
    "FAULTS",
    "SHORT",
    "Fault",
    "FaultRun",
    "fault_task",
    "injection_points",
    "RUN_CORES",
    "realtime_workers",
    "run_campaign",
]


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


RUN_CORES = 2
"""The cores a lockstep run with its emulated devices is given: its loop and the board's
emulator take 0.7-1.0 of a core here (measured in ``ps`` beside the default job: the loop
0.53, the emulated board 0.48), and the machine needs the rest for the run's helpers, the
camera's worker and everything else. Two at once on two cores missed periods in every
run (the short campaign: 9 missed periods, 3 of 4 runs ended before their fault, one on
a starved board) where one at a time missed none."""


def realtime_workers(asked: int | None) -> tuple[int, str]:
    """How many lockstep runs go at once on this machine, and why: one per
    :data:`RUN_CORES` cores (each run holds its period in real time, with the board's
    emulator and the robot's beside its loop; more at once would steal each other's
    periods, and a late period is a fault the campaign did not inject), at least one; and
    one at a time where SCHED_FIFO is refused (at normal priority the runs share the cores
    with everything else)."""
    from hardware.realtime import realtime_refused

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cores = cores or 1
    most = max(1, cores // RUN_CORES)
    refused = realtime_refused()
    if refused is not None and (asked is None or asked > 1):
        return 1, (
            f"1{'' if asked is None else f', not {asked}'}: real time is refused here "
            f"({refused}), and runs at normal priority would steal each other's periods"
        )
    each = f"one per {RUN_CORES} cores, as each run and its emulators hold a period in real time"
    if asked is None:
        return most, f"{each} ({cores} cores)"
    if asked > most:
        return most, f"{most}, not {asked}: {each} ({cores} cores; more would steal periods)"
    return asked, f"{asked} (asked; this machine has {cores} cores)"


def fault_task(task: dict) -> dict:
    """One fault at one point (all its attempts), as an executor's task: ``scene`` (a
    scene file), ``fault``, ``point``, ``period``, ``folder``. Returns the run's record
    with ``wall_s`` and ``worker``. Off a main thread (a Dask worker's), in a child
    process."""
    if threading.current_thread() is not threading.main_thread():
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(
            1, mp_context=ctx, initializer=end_with_parent, initargs=(os.getpid(),)
        ) as one:  # (killed when this process ends: twin.lineage)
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
