"""``twincell study``: a study file's trials on all cores or a Dask cluster."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path

__all__ = ["add_study"]


class _Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system ending the job, ``kill``): stopped as Ctrl-C stops."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


def _cmd_study(args: argparse.Namespace) -> int:
    from twin.campaigns.studies import load_study, run_study
    from twin.campaigns.studies.outputs import best_trial
    from twin.cli.executors import executor_from_args

    study = load_study(Path(args.study))  # (every key checked before a trial runs)
    folder = Path(args.output)
    make, where = executor_from_args(args, os.cpu_count() or 1)
    print(
        f"study {study.name}: {study.trials} trials of {study.scene.name} ({study.mode}), "
        f"{study.sampler} sampler, seed {study.seed}, batches of {study.batch}, on {where}"
    )
    tty = sys.stderr.isatty()

    def progress(line: str) -> None:
        sys.stderr.write(("\r" + line + "   ") if tty else line + "\n")
        sys.stderr.flush()

    main_thread = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        optuna_study = run_study(study, folder, make, args.resume, progress)
    except KeyboardInterrupt as e:
        how = "stopped by SIGTERM" if isinstance(e, _Terminated) else "stopped"
        print(f"\n{how}: {folder} is consistent; go on with --resume", file=sys.stderr)
        return 143 if isinstance(e, _Terminated) else 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, before)
    if tty:
        sys.stderr.write("\n")
    best = best_trial(study, optuna_study)
    if best is None:
        print(f"no trial met the constraints; {folder / 'trials.csv'}, {folder / 'study.html'}")
        return 3
    values = ", ".join(
        f"{o.key} = {v:.6g}" for o, v in zip(study.objectives, best.values, strict=True)
    )
    print(
        f"best: trial {best.number}, {values}; {folder / 'best.toml'} (twincell run it), "
        f"{folder / 'trials.csv'}, {folder / 'study.html'}"
    )
    return 0


def add_study(sub: argparse._SubParsersAction) -> None:
    from twin.cli.executors import add_executor_arguments

    p = sub.add_parser(
        "study",
        help="search a cell's layout and settings with the whole pipeline in the loop",
        description=(
            "Run a study file's trials (scene keys varied within ranges, each trial the "
            "whole pipeline: the twin's camera, the vision, the path, the run) with "
            "Optuna's samplers (grid, random, TPE, NSGA-II), on local worker processes or "
            "a Dask cluster, into DIR: trials.csv, best.toml (runnable with twincell run), "
            "study.html and Optuna's journal (--resume goes on with a stopped study). A "
            "study's results do not depend on how many workers ran it."
        ),
    )
    p.add_argument("study", metavar="STUDY.toml")
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="the study's folder")
    add_executor_arguments(p, "local worker processes (default: one a core)")
    p.add_argument("--resume", action="store_true", help="go on with the study in DIR")
    p.set_defaults(func=_cmd_study)
