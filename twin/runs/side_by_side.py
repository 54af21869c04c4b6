"""The twin's cases side by side: each in a process of its own, on its own core, its
share of the path shared with the main process, which hands a signal it gets to them (the
cases end at a period's start, their records kept)."""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
import os
import signal
from collections.abc import Callable
from multiprocessing.managers import SyncManager
from pathlib import Path

from twin.files.scene import Scene
from twin.lineage import end_with_parent, parent_gone
from twin.runs.options import load_run_scene
from twin.runs.sinks import CaseSinks, case_summary, run_case_into
from twin.signals import FLAG, SIGNALS, SignalStopError

__all__ = ["STOP_KEY", "StopRequestedError", "run_side_by_side", "run_twin_case"]

log = logging.getLogger("twincell.run")

STOP_KEY = "__stop__"  # in the shared dict: why the cases must stop


def run_side_by_side(
    scene: Scene,
    cases: tuple[str, ...],
    config: tuple[int, int, int],
    sinks: dict[str, CaseSinks],
    camera: str | None = None,
    parts: int | None = None,
    on_progress: Callable[[str, float], None] | None = None,
) -> dict[str, dict]:
    """Each of ``cases`` on its own twin in its own process, into ``sinks[case]``: their
    summaries, however each ended (a signal here is handed to the workers first). The
    workers take ``scene`` as it is (pickled), not its file again."""
    log.info(f"  running {', '.join(cases)} side by side ({len(cases)} processes)")
    ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    manager = SyncManager(ctx=ctx)
    here = os.getpid()
    manager.start(_manager_start, (here,))  # (it must outlive the cases' records)
    try:
        with concurrent.futures.ProcessPoolExecutor(
            len(cases), mp_context=ctx, initializer=_signals_to_own_flag, initargs=(here,)
        ) as pool:
            shares = manager.dict({case: 0.0 for case in cases})
            futures = {
                case: pool.submit(
                    _case_in_worker,
                    scene,
                    case,
                    config,
                    sinks[case],
                    shares,
                    camera,
                    parts,
                )
                for case in cases
            }
            _await_cases(futures, shares, cases, on_progress)
            return {case: f.result() for case, f in futures.items()}
    finally:
        manager.shutdown()


def _manager_start(parent: int) -> None:
    """The manager's: the run's signals ignored (Ctrl-C at a terminal reaches the whole
    process group; the shared dict must outlive the cases); killed when the main process
    ``parent`` ends (the cases then stop on their own: :class:`_Progress`)."""
    for sig in SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    end_with_parent(parent, signal.SIGKILL)


_WORKER = {"parent": 0, "busy": False}
"""A worker's: the main process's pid, and whether a case is running here."""


def _signals_to_own_flag(parent: int) -> None:
    """A worker's: the run's signals recorded in its own flag (a fresh one: the fork's
    copy may hold the parent's), which its case loop ends on, as the main process's
    (``shares[STOP_KEY]``) does; SIGTERM when the main process ``parent`` ends (killed:
    the case ends with its record, then the worker; twin.lineage)."""
    FLAG.clear()
    _WORKER.update(parent=parent, busy=False)
    for sig in SIGNALS:
        signal.signal(sig, _on_signal)
    end_with_parent(parent, signal.SIGTERM)


def _on_signal(signum: int, frame: object) -> None:
    """A worker's handler: the flag (:mod:`twin.signals`); an idle worker whose main
    process is gone ends now (nothing to keep, nobody to serve)."""
    FLAG.record(signum, frame)
    if not _WORKER["busy"] and parent_gone(_WORKER["parent"]):
        os._exit(128 + signum)


def _case_in_worker(*args) -> dict:
    """:func:`run_twin_case` in a side-by-side worker; the worker ends after it where the
    main process is gone (its result would go nowhere, and it would wait for work for
    ever: the pool's queue is held open by the worker itself)."""
    _WORKER["busy"] = True
    try:
        return run_twin_case(*args)
    finally:
        _WORKER["busy"] = False
        if parent_gone(_WORKER["parent"]):
            os._exit(128 + (FLAG.signum or signal.SIGTERM))


def _await_cases(futures: dict, shares, cases: tuple[str, ...], on_progress) -> None:
    """Wait for the workers, passing each case's share of its path to ``on_progress``;
    a signal meanwhile is handed to the workers (``shares[STOP_KEY]``), whose cases end
    there and come back with their records."""
    told = False
    while not all(f.done() for f in futures.values()):
        concurrent.futures.wait(list(futures.values()), timeout=0.2)
        if FLAG.raised and not told:  # (a signal: the workers' cases end, with records)
            shares[STOP_KEY] = (FLAG.why, FLAG.how)
            log.warning(f"  stopping the cases: {FLAG.why}")
            told = True
            continue
        if on_progress is not None:
            for c in cases:
                on_progress(c, min(shares[c], 1.0))


class _Progress:
    """A worker's progress callback: its share of the path into the shared dict; and
    where the main process asked the cases to stop, the stop (an error in the case's
    loop, which ends it with its record)."""

    def __init__(self, shares, case: str) -> None:
        self.shares, self.case = shares, case

    def __call__(self, fraction: float) -> None:
        try:
            self.shares[self.case] = fraction
            stop = self.shares.get(STOP_KEY)
        except (OSError, EOFError) as e:  # (the manager killed with the main process)
            raise StopRequestedError(
                "the run's main process ended (its shared progress is gone)", "terminated"
            ) from e
        if stop is not None:
            raise StopRequestedError(*stop)


class StopRequestedError(SignalStopError):
    """The main process of a side-by-side run asked this case to stop (a signal it got:
    its words and ``how``)."""


def run_twin_case(
    scene: Scene | str,
    case: str,
    config: tuple[int, int, int],
    sinks: CaseSinks | str,
    shares: dict | None = None,
    camera: str | None = None,
    parts: int | None = None,
    exact_model: bool = False,
) -> dict:
    """One case on its own twin, in a worker process: ``scene`` (or its file's path, then
    loaded with ``exact_model``); its CSV and events go into the run folder (``sinks``,
    or a folder's path) as in a sequential run; its progress into ``shares[case]`` (a
    shared dict); its summary comes back, however it ended."""
    from twin.plants.twin import TwinPlant

    if not isinstance(sinks, CaseSinks):
        sinks = CaseSinks(Path(sinks))
    if not isinstance(scene, Scene):
        scene = load_run_scene(scene, exact_model)
    plant = TwinPlant(scene)
    try:
        progress = None if shares is None else _Progress(shares, case)
        result, recorded, error = run_case_into(
            sinks, scene, case, config, plant, camera, parts, progress
        )
    finally:
        plant.close()
    if result is None:  # (an error that left no record: it goes up)
        raise error
    if error is not None and not isinstance(error, Exception):
        raise error  # (KeyboardInterrupt and the like: not the case's to keep)
    return case_summary(result, recorded)
