"""How a case ended: the words and the kind of the error that ended it, and the
record it carries up (a case that fails hands its result up on the error)."""

from __future__ import annotations

from twin.case.result import CaseResult
from twin.signals import SignalStopError

__all__ = ["case_result_of"]


def _ending(e: BaseException) -> tuple[str, str]:
    """How a case that raised ``e`` ended (a signal's: ``interrupted``, Ctrl-C;
    ``terminated``, SIGTERM; ``hung_up``, SIGHUP; ``error``: anything else), and why, in
    words."""
    if isinstance(e, SignalStopError):
        return e.how, str(e)
    if isinstance(e, KeyboardInterrupt):  # (a caller without twin.signals' handlers)
        return "interrupted", "interrupted (Ctrl-C)"
    return "error", f"{type(e).__name__}: {e}"


def case_result_of(e: BaseException) -> CaseResult | None:
    """The record of the case that ``e`` ended (:func:`run_case` hands it up on the
    error it raises), or None when the error came before the case's loop."""
    return getattr(e, "case_result", None)
