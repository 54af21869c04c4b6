"""One verdict a line: what was checked, what was found, and where it failed what to do;
as a table for a terminal and as JSON for scripts."""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["Verdict", "all_pass", "failed", "passed", "table"]


@dataclass(frozen=True)
class Verdict:
    """``item``: what was checked (``robot: joints``); ``status``: ``pass``, ``fail``,
    ``warn`` (works, but not as it should for a real run) or ``skip`` (not asked for);
    ``found``: what was measured, in words; ``todo``: what to do where it is not a pass."""

    item: str
    status: str
    found: str
    todo: str = ""

    def __post_init__(self) -> None:
        if self.status not in ("pass", "fail", "warn", "skip"):
            raise ValueError(f"a verdict's status is pass, fail, warn or skip: {self.status!r}")

    def as_dict(self) -> dict:
        return asdict(self)


def passed(item: str, found: str) -> Verdict:
    return Verdict(item, "pass", found)


def failed(item: str, found: str, todo: str) -> Verdict:
    return Verdict(item, "fail", found, todo)


def all_pass(verdicts: list[Verdict]) -> bool:
    """Whether nothing failed (warnings and skips let a cell go on)."""
    return all(v.status != "fail" for v in verdicts)


def table(verdicts: list[Verdict], width: int = 100) -> str:
    """The verdicts one a line: status, item, what was found; below a failure or a
    warning, what to do."""
    if not verdicts:
        return "(nothing was checked)"
    w = max(len(v.item) for v in verdicts)
    mark = {"pass": "PASS", "fail": "FAIL", "warn": "WARN", "skip": "skip"}
    lines = []
    for v in verdicts:
        lines.append(f"{mark[v.status]}  {v.item:<{w}}  {v.found}")
        if v.todo and v.status in ("fail", "warn"):
            lines.append(f"      {'':<{w}}  -> {v.todo}")
    return "\n".join(lines)
