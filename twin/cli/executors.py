"""The campaigns' flags for where their tasks run: ``--workers N`` or ``--cluster
ADDRESS`` (:func:`twin.campaigns.executors.executor_for`)."""

from __future__ import annotations

import argparse

__all__ = ["add_executor_arguments", "executor_from_args"]


def add_executor_arguments(p: argparse.ArgumentParser, workers_help: str) -> None:
    """``--workers N`` and ``--cluster ADDRESS``, one or the other."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N", help=workers_help)
    g.add_argument(
        "--cluster",
        metavar="tcp://HOST:8786",
        help="a Dask scheduler's address (pip install 'twincell[cluster]'; docs/studies.md)",
    )


def executor_from_args(args: argparse.Namespace, default_workers: int):
    """The executor maker ``--workers``/``--cluster`` ask for, and where it runs in words."""
    from twin.campaigns.executors import executor_for

    return executor_for(args.workers, args.cluster, default_workers)
