"""A study's driver: Optuna's ask and tell, here only (workers know nothing of it), its
journal file in the study's folder (``journal.log``; not SQLite, which Optuna's docs
warn against for parallel use), and the trials on a ``concurrent.futures`` executor.

Trials are asked in batches of the study's ``batch`` and told in trial order once the
whole batch is in, each batch's sampler seeded from the study's seed and the batch's
number: what a study asks depends only on its file and the trials told before, not on
how many workers ran it or which finished first. A stopped study (Ctrl-C, a killed
driver) resumes with ``--resume``: the trials it had asked and not told are run with the
values they were given and told first, then the study goes on as if never stopped.

A worker that dies in a trial (a process pool broken, a Dask worker killed) gets that
trial run again, at most :data:`twin.campaigns.executors.RETRIES` times, then it is recorded failed;
a trial that raises is recorded failed with its error and the study goes on.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

from twin.campaigns.executors import TaskRunner
from twin.campaigns.studies.keys import StudyError
from twin.campaigns.studies.spec import Study
from twin.campaigns.studies.trial import run_trial

__all__ = ["run_study"]

_JOURNAL = "journal.log"


def _optuna():
    try:
        import optuna
    except ImportError as e:  # (a dependency; said plainly where it is missing)
        raise StudyError("studies need optuna: pip install optuna") from e
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _distributions(study: Study):
    optuna = _optuna()
    out = {}
    for p in study.params:
        if p.choices is not None:
            out[p.key] = optuna.distributions.CategoricalDistribution(list(p.choices))
        else:
            out[p.key] = optuna.distributions.FloatDistribution(p.lo, p.hi, step=p.step)
    return out


def _grid(study: Study) -> dict[str, list]:
    out = {}
    for p in study.params:
        if p.choices is not None:
            out[p.key] = list(p.choices)
        else:
            n = int(round((p.hi - p.lo) / p.step))
            out[p.key] = [round(p.lo + k * p.step, 12) for k in range(n + 1)]
    return out


def _sampler(study: Study, batch_index: int):
    optuna = _optuna()
    seed = study.seed * 100003 + batch_index
    if study.sampler == "grid":
        return optuna.samplers.GridSampler(_grid(study), seed=seed)
    if study.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if study.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    startup = max(10, 2 * study.batch)
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup)


def _open(study: Study, folder: Path, resume: bool):
    optuna = _optuna()
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    journal = folder / _JOURNAL
    if journal.exists() and not resume:
        raise StudyError(
            f"{folder}: a study is there already; --resume goes on with it, or name another folder"
        )
    if resume and not journal.exists():
        raise StudyError(f"{folder}: no study to resume (no {_JOURNAL})")
    storage = JournalStorage(JournalFileBackend(str(journal)))
    directions = [o.direction for o in study.objectives]
    return optuna.create_study(
        study_name=study.name, storage=storage, directions=directions, load_if_exists=True
    )


@contextlib.contextmanager
def _deferred_stop():
    """SIGINT and SIGTERM held back for the block (acted on at its end). By the handlers,
    not the signal mask: the kernel hands a process's signal to any thread that does not
    block it (the executor's own threads), and Python then runs the handler in the main
    thread wherever it is; a stop could land between two asks of a batch, and the study
    resumed would ask the rest of it in another state (seen: a resumed study's fourth
    trial with other values). Off the main thread, nothing is held (no handlers there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: object) -> None:
        held.append(signum)

    before = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        # (ignored stays ignored; a handler not set from Python could not be put back)
        if signal.getsignal(sig) not in (signal.SIG_IGN, None):
            before[sig] = signal.signal(sig, hold)
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
        if held:
            signal.raise_signal(held[0])  # (to the handler it had: KeyboardInterrupt, ...)


def _task(study: Study, folder: Path, number: int, values: dict) -> dict:
    from twin.campaigns.studies.spec import scene_values

    keys = list(
        dict.fromkeys([o.key for o in study.objectives] + [c.key for c in study.constraints])
    )
    return {
        "number": number,
        "values": scene_values(study, values),
        "scene_data": study.base,
        "mode": study.mode,
        "folder": str(folder / "trials" / f"{number:05d}"),
        "keys": keys,
        "keep": study.keep != "none",
        "report": study.reports,
    }


def _tell(optuna_study, study: Study, trial, result: dict) -> None:
    """Tell ``trial`` (an ``optuna.Trial``) its result: its figures, seconds, worker and
    error as user attributes, its constraints (met at 0 or below), its values or its
    failure."""
    optuna = _optuna()
    figures = result.get("figures") or {}
    values = [figures.get(o.key) for o in study.objectives]
    for k in ("seconds", "worker", "error"):
        trial.set_user_attr(k, result.get(k))
    trial.set_user_attr("figures", figures)
    for c in study.constraints:
        trial.set_constraint(c.name, c.violation(figures.get(c.key)))
    numbers = all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
    )
    if result.get("status") == "complete" and numbers:
        optuna_study.tell(trial, values)
        return
    if result.get("status") == "complete":  # it ran, and an objective's figure is null
        said = ", ".join(f"{o.key} = {v}" for o, v in zip(study.objectives, values, strict=True))
        trial.set_user_attr("error", f"no objective value: {said}")
    optuna_study.tell(trial, state=optuna.trial.TrialState.FAIL)


def run_study(
    study: Study,
    folder: Path,
    make_executor: Callable[[], concurrent.futures.Executor],
    resume: bool = False,
    progress: Callable[[str], None] | None = None,
) -> object:
    """Run ``study`` into ``folder``; returns the Optuna study (its trials, its best)."""
    from twin.campaigns.studies.outputs import write_outputs

    optuna = _optuna()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    optuna_study = _open(study, folder, resume)
    dists = _distributions(study)
    runner = TaskRunner(make_executor, run_trial, lambda t: t["number"], _lost)
    t0 = time.perf_counter()
    ran = 0
    failed_now: list[int] = []
    try:
        # the trials asked and not told (a stopped study's): run with their own values
        running = [t for t in optuna_study.get_trials(deepcopy=False) if t.state.name == "RUNNING"]
        # a trial asked without all its values (the driver killed mid-ask): failed
        for t in [t for t in running if set(t.params) != set(dists)]:
            trial = optuna.trial.Trial(optuna_study, t._trial_id)
            trial.set_user_attr("error", "asked incompletely: the driver was killed then")
            optuna_study.tell(trial, state=optuna.trial.TrialState.FAIL)
            running.remove(t)
        if running:
            tasks = [_task(study, folder, t.number, dict(t.params)) for t in running]
            results = runner.run(tasks)
            for t in sorted(running, key=lambda t: t.number):
                trial = optuna.trial.Trial(optuna_study, t._trial_id)
                _tell(optuna_study, study, trial, results[t.number])
        while True:
            told = len(optuna_study.get_trials(deepcopy=False))
            if told >= study.trials:
                break
            batch_index = told // study.batch
            optuna_study.sampler = _sampler(study, batch_index)
            size = min(study.batch, study.trials - told)
            with _deferred_stop():  # (a batch is asked whole: each trial with all its values)
                asked = [optuna_study.ask(dists) for _ in range(size)]
            tasks = [_task(study, folder, t.number, dict(t.params)) for t in asked]
            failed_now.clear()  # (this batch's, not yet told)

            def done(res: dict, told=told, in_batch=[0]) -> None:  # noqa: B006
                nonlocal ran
                ran += 1
                in_batch[0] += 1
                if res.get("status") != "complete":
                    failed_now.append(res["number"])
                if progress is not None:
                    progress(
                        _progress_line(
                            optuna_study, study, told + in_batch[0], ran, t0, len(failed_now)
                        )
                    )

            results = runner.run(tasks, done)
            for trial in asked:  # (in trial order, whichever finished first)
                _tell(optuna_study, study, trial, results[trial.number])
            write_outputs(study, optuna_study, folder, page=False)  # (the page at the end)
    finally:
        runner.close()
        write_outputs(study, optuna_study, folder)
    return optuna_study


def _lost(task: dict, why: str) -> dict:
    """A trial given up (its worker died every time): failed, and why."""
    return {
        "number": task["number"],
        "status": "failed",
        "error": why,
        "figures": {},
        "seconds": None,
        "worker": None,
    }


def _progress_line(optuna_study, study: Study, done: int, ran: int, t0: float, failed: int) -> str:
    """Trials done, failed, the best so far and the time left (at this run's pace)."""
    failed += sum(t.state.name == "FAIL" for t in optuna_study.get_trials(deepcopy=False))
    elapsed = time.perf_counter() - t0
    left = (study.trials - done) * elapsed / max(ran, 1)
    best = ""
    if len(study.objectives) == 1:
        try:
            best = f", best so far {optuna_study.best_value:.4g}"
        except ValueError:  # (none told yet)
            best = ""
    return f"trials {done}/{study.trials}, failed {failed}{best}, about {left / 60:.1f} min left"
