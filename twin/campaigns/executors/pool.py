"""Executors for campaigns, and a runner that survives their workers' deaths.

:func:`local_executor` makes a pool of spawned processes (a fresh interpreter each: its
own PyBullet client, which cannot be shared between threads or passed between
processes), BLAS and numba on one thread a worker; :func:`cluster_executor` Dask's
``Client(address).get_executor()`` (the ``twincell[cluster]`` extra). Both are given as
a function that makes the executor, so :class:`TaskRunner` can make a new one when a
local pool breaks.

A task whose worker died (a pool broken by a SIGKILLed process, a Dask worker lost) is
run again, at most :data:`RETRIES` times, then given up: its result is what the caller's
``lost`` says. A local pool breaks whole when one of its processes dies, failing every
task in flight or queued without saying whose process it was: those tasks are then run
one at a time, so a death counts against the task that died. A task that raises is
given up at once, with what it raised (campaign tasks catch their own errors and return
them as data: this is for the rest).
"""

from __future__ import annotations

import concurrent.futures
import os
import socket
from collections.abc import Callable, Hashable, Sequence

from control.errors import TwincellError
from twin.lineage import end_with_parent

__all__ = [
    "RETRIES",
    "TaskRunner",
    "cluster_executor",
    "executor_for",
    "local_executor",
    "worker_id",
]

RETRIES = 2
"""Runs again of a task whose worker died, before it is given up."""

_ONE_THREAD = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}

MakeExecutor = Callable[[], concurrent.futures.Executor]

# Dask's exceptions for a task whose worker was lost (by name: Dask is an optional extra)
_WORKER_LOST = {"KilledWorker", "CommClosedError", "FutureCancelledError", "CancelledError"}


def worker_id() -> str:
    """The process a task ran in, as its result says: ``host:pid``."""
    return f"{socket.gethostname()}:{os.getpid()}"


def local_executor(workers: int) -> MakeExecutor:
    """A maker of a pool of ``workers`` spawned processes."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")  # (a fresh interpreter: its own PyBullet)

    def make() -> concurrent.futures.Executor:
        # one thread a worker for BLAS and numba: the workers fill the cores (each with
        # two threads, two workers ran 1.17x one; with one, 1.58x, measured)
        saved = {k: os.environ.get(k) for k in _ONE_THREAD}
        os.environ.update(_ONE_THREAD)
        try:
            pool = concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=ctx, initializer=end_with_parent, initargs=(os.getpid(),)
            )  # (each killed when this process ends: twin.lineage)
            pool.submit(int, 0).result()  # (its processes started now, with these)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        return pool

    return make


def cluster_executor(address: str) -> MakeExecutor:
    """A maker of an executor on the Dask scheduler at ``address`` (connected now)."""
    try:
        from distributed import Client
    except ImportError as e:
        raise TwincellError(
            "--cluster needs Dask's distributed: pip install 'twincell[cluster]'"
        ) from e
    try:
        client = Client(address, timeout="30s")
    except OSError as e:
        raise TwincellError(f"--cluster {address}: no Dask scheduler answers there ({e})") from e

    def make() -> concurrent.futures.Executor:
        return client.get_executor(pure=False)  # (a trial run twice is run twice)

    return make


class TaskRunner:
    """Runs tasks on an executor, each again where its worker died.

    Args:
        make_executor: Makes the executor (again, when a local pool broke).
        fn: The task function (module level, picklable), ``fn(task) -> result``.
        key: A task's identity in the results (``key(task)``).
        lost: The result of a task given up: ``lost(task, why)``.
    """

    def __init__(
        self,
        make_executor: MakeExecutor,
        fn: Callable[[dict], dict],
        key: Callable[[dict], Hashable],
        lost: Callable[[dict, str], dict],
    ) -> None:
        self.make, self.fn, self.key, self.lost = make_executor, fn, key, lost
        self.executor = make_executor()

    def _submit(self, tasks: Sequence[dict]) -> dict:
        try:
            return {self.executor.submit(self.fn, t): t for t in tasks}
        except concurrent.futures.process.BrokenProcessPool:  # (a worker died idle)
            self._renew()
            return {self.executor.submit(self.fn, t): t for t in tasks}

    def _renew(self) -> None:
        _shutdown(self.executor, wait=False)
        self.executor = self.make()

    def run(self, tasks: Sequence[dict], on_done: Callable[[dict], None] | None = None) -> dict:
        """Every task's result by its key; ``on_done(result)`` as each is in."""
        results: dict = {}
        tries = {self.key(t): 0 for t in tasks}

        def take(task: dict, res: dict | None) -> None:
            if res is not None:
                results[self.key(task)] = res
                if on_done is not None:
                    on_done(res)

        pending, broken = self._pass(list(tasks), tries, take)
        while pending:  # (a Dask worker's lost tasks: each known to be its worker's)
            more, b = self._pass(pending, tries, take)
            pending, broken = more, broken + b
        # A local pool broke: every task in flight or queued failed with it, and which
        # one's process died is not said. Each is run alone (on a new pool) until it
        # ends: a death then is its own, counted, and run again at most RETRIES times.
        for task in broken:
            while True:
                res, dead = self._run_alone(task, tries)
                if not dead or res is not None:
                    take(task, res)
                    break
        return results

    def _pass(self, tasks: list[dict], tries: dict, take) -> tuple[list[dict], list[dict]]:
        """Tasks at once: those to run again (a worker lost, counted) and those a broken
        pool failed (not counted)."""
        futures = self._submit(tasks)
        again: list[dict] = []
        broken: list[dict] = []
        for f in concurrent.futures.as_completed(futures):
            task = futures[f]
            res, dead = self._outcome(f, task, tries, again)
            if dead == "pool":
                broken.append(task)
            else:
                take(task, res)
        if broken:
            self._renew()
        return again, broken

    def _run_alone(self, task: dict, tries: dict) -> tuple[dict | None, bool]:
        """``task`` alone: its result (None: to run again), and whether its worker died."""
        f = next(iter(self._submit([task])))
        res, dead = self._outcome(f, task, tries, [])
        if dead == "pool":
            self._renew()
            res = self._died(task, tries, RuntimeError("its process died"), [])
        return res, dead is not None

    def _outcome(self, f, task: dict, tries: dict, again: list) -> tuple[dict | None, str | None]:
        """A finished future's result and how its worker fared: None (it ran), "lost" (a
        Dask worker lost: counted, ``again`` has the task when it may run again) or
        "pool" (a local pool broke: not counted here)."""
        try:
            return f.result(), None
        except (concurrent.futures.process.BrokenProcessPool, OSError):
            return None, "pool"
        except Exception as e:
            if type(e).__name__ in _WORKER_LOST:
                return self._died(task, tries, e, again), "lost"
            return self.lost(task, f"it raised {type(e).__name__}: {e}"), None  # (not again)

    def _died(self, task: dict, tries: dict, e: Exception, pending: list) -> dict | None:
        k = self.key(task)
        tries[k] += 1
        if tries[k] <= RETRIES:
            pending.append(task)
            return None
        return self.lost(task, f"its worker died {tries[k]} times ({type(e).__name__}: {e})")

    def close(self) -> None:
        _shutdown(self.executor, wait=True)


def _shutdown(executor: concurrent.futures.Executor, wait: bool) -> None:
    """Shut down, the tasks not begun cancelled (Dask's executor takes only ``wait``)."""
    if isinstance(executor, concurrent.futures.ProcessPoolExecutor):
        executor.shutdown(wait=wait, cancel_futures=True)
    else:
        executor.shutdown(wait=wait)


def executor_for(
    workers: int | None, cluster: str | None, default_workers: int
) -> tuple[MakeExecutor, str]:
    """The executor maker for a Dask ``cluster``'s address, else ``workers`` local
    processes (None: ``default_workers``), and where it runs in words."""
    if cluster:
        return cluster_executor(cluster), f"the Dask cluster at {cluster}"
    if workers is not None and workers < 1:
        raise TwincellError(f"--workers: expected 1 or more, got {workers}")
    workers = workers or default_workers
    return local_executor(workers), f"{workers} local worker{'s' if workers > 1 else ''}"
