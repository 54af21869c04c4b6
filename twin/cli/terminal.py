"""The terminal's side of a run: the library's lines (the ``twincell`` loggers) printed
as they come, info on stdout and warnings on stderr, and each running case's share of its
path as one progress line on stderr (a terminal only)."""

from __future__ import annotations

import logging
import sys

__all__ = ["Progress", "show_lines"]


class _Lines(logging.Handler):
    """Each record's message on its own line: stdout below WARNING, stderr from it (the
    streams looked up when written, so that a caller's redirection is followed); a
    progress line showing is ended first."""

    def __init__(self, progress: Progress) -> None:
        super().__init__(logging.INFO)
        self.progress = progress

    def emit(self, record: logging.LogRecord) -> None:
        self.progress.end_line()
        out = sys.stdout if record.levelno < logging.WARNING else sys.stderr
        print(record.getMessage(), file=out, flush=True)


class Progress:
    """``progress(case, fraction)``: the cases' shares of their paths, one line on
    stderr redrawn in place (nothing where stderr is not a terminal)."""

    def __init__(self) -> None:
        self.shares: dict[str, float] = {}
        self.showing = False

    def __call__(self, case: str, fraction: float) -> None:
        if not sys.stderr.isatty():
            return
        self.shares[case] = min(max(fraction, 0.0), 1.0)
        running = {c: f for c, f in self.shares.items() if f < 1.0 or c == case}
        if len(running) == 1:
            n = int(30 * self.shares[case])
            text = f"  {case:<7} [{'#' * n}{'.' * (30 - n)}] {100 * self.shares[case]:5.1f}%"
        else:
            text = "  " + "  ".join(f"{c} {100 * f:5.1f}%" for c, f in running.items())
        sys.stderr.write(f"\r{text}")
        sys.stderr.flush()
        self.showing = True

    def end_line(self) -> None:
        """Ends the progress line, so that what comes next starts a line of its own."""
        if self.showing:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.showing = False
            self.shares = {c: f for c, f in self.shares.items() if f < 1.0}


def show_lines() -> Progress:
    """The ``twincell`` loggers' lines on the terminal from here on (once per process),
    and the progress line that goes with them."""
    logger = logging.getLogger("twincell")
    for h in logger.handlers:
        if isinstance(h, _Lines):
            return h.progress
    progress = Progress()
    logger.addHandler(_Lines(progress))
    logger.setLevel(logging.INFO)
    logger.propagate = False
    return progress
