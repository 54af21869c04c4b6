"""A run folder's figures (each drawn once, :mod:`twin.report.figures`) and its
contour-tracking report page (:func:`inspect_run`), read back from the folder's files."""

from twin.report.figures import plot_run, report_figures
from twin.report.page import inspect_run

__all__ = ["inspect_run", "plot_run", "report_figures"]
