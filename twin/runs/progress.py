"""A one-line progress bar for long runs, on a terminal only."""

from __future__ import annotations

import sys
from collections.abc import Callable

__all__ = ["progress_bar"]


def progress_bar(label: str) -> Callable[[float], None]:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""
    tty = sys.stderr.isatty()

    def show(frac: float) -> None:
        if not tty:
            return
        frac = min(max(frac, 0.0), 1.0)
        n = int(30 * frac)
        sys.stderr.write(f"\r  {label:<7} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}%")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
