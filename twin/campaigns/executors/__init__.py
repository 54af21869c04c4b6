"""Where a campaign's tasks run: a local process pool or a Dask cluster, behind one
``concurrent.futures`` interface, and the runner that runs a task again where its worker
died (:mod:`twin.campaigns.executors.pool`). Studies, the fault campaign and the model-error draws
use it; a task is a module-level function of plain data in, plain data out."""

from twin.campaigns.executors.pool import (
    RETRIES,
    TaskRunner,
    cluster_executor,
    executor_for,
    local_executor,
    worker_id,
)

__all__ = [
    "RETRIES",
    "TaskRunner",
    "cluster_executor",
    "executor_for",
    "local_executor",
    "worker_id",
]
