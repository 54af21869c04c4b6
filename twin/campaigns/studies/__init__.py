"""Studies: a cell's layout and settings searched with the whole pipeline in the loop
(the study file, :mod:`twin.campaigns.studies.spec`; scene and summary keys, :mod:`.keys`; one
trial in a worker, :mod:`.trial`; Optuna's ask and tell on an executor, :mod:`.driver`;
what a study writes, :mod:`.outputs`)."""

from twin.campaigns.studies.driver import run_study
from twin.campaigns.studies.keys import StudyError
from twin.campaigns.studies.spec import Study, load_study

__all__ = [
    "Study",
    "StudyError",
    "load_study",
    "run_study",
]
