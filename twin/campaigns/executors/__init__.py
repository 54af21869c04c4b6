"""Where a campaign's tasks run: a local process pool or a Dask cluster, behind one
``concurrent.futures`` interface, and the runner that runs a task again where its worker
died (:mod:`twin.campaigns.executors.pool`). Studies, the fault campaign and the model-error draws
use it; a task is a module-level function of plain data in, plain data out."""

from twin.campaigns.executors.pool import (
    RETRIES,
    TaskRunner,
    add_executor_arguments,
    cluster_executor,
    executor_from_args,
    local_executor,
    worker_id,
)

__all__ = [
    "RETRIES",
    "TaskRunner",
    "add_executor_arguments",
    "cluster_executor",
    "executor_from_args",
    "local_executor",
    "worker_id",
]
