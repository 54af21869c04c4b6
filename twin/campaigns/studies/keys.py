"""Scene keys and summary keys, as a study names them.

A scene key is a path into a scene file's tables: ``part[0].position_m[0]``,
``vision.tilt_deg``, ``control.thresholds[3]`` (tables by name, arrays by index). A
summary key is a case and a figure of its summary.json: ``system.D_part_max_mm``,
``system.q7.travel_m``, ``held.completed``, or a count of its events,
``held.count.joint_limit`` (of a joint: ``held.count.joint_limit.q4``), or its events in
time order, ``held.sequence`` (each ``KIND`` or ``KIND.qN``: ``["joint_limit.q4",
"wrist_singularity", "boundary"]``), which a constraint's ``order`` is matched against.
"""

from __future__ import annotations

import copy
import re

from control.errors import TwincellError

__all__ = [
    "StudyError",
    "event_sequence",
    "get_key",
    "order_missing",
    "parse_key",
    "set_key",
    "summary_value",
    "with_values",
]

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


class StudyError(TwincellError):
    """A study file or its keys are wrong; the message says which and how."""


def parse_key(key: str) -> list[str | int]:
    """``a.b[2].c`` to ``["a", "b", 2, "c"]``."""
    out: list[str | int] = []
    for piece in key.split("."):
        m = _PART.match(piece)
        if m is None:
            raise StudyError(f"{key!r}: not a scene key (tables by name, arrays by [index])")
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return out


def get_key(data: dict, key: str) -> object:
    """The value at ``key`` in a scene's tables; :class:`StudyError` where there is none."""
    node: object = data
    for step in parse_key(key):
        if isinstance(step, int):
            if not isinstance(node, list) or step >= len(node):
                raise StudyError(f"{key!r}: the scene has no item [{step}] there")
        elif not isinstance(node, dict) or step not in node:
            raise StudyError(f"{key!r}: the scene has no key {step!r} there")
        node = node[step]
    return node


def set_key(data: dict, key: str, value: object) -> dict:
    """A copy of ``data`` with ``key`` set to ``value`` (the key must exist)."""
    get_key(data, key)
    out = copy.deepcopy(data)
    node: object = out
    steps = parse_key(key)
    for step in steps[:-1]:
        node = node[step]
    node[steps[-1]] = value
    return out


def with_values(data: dict, values: dict[str, object]) -> dict:
    """A copy of ``data`` with each scene key of ``values`` set (each key must exist)."""
    for key, v in values.items():
        data = set_key(data, key, v)
    return data


def summary_value(summary: dict, key: str) -> object:
    """A summary key's value in a run's summary.json (None where the figure is null)."""
    case, _, rest = key.partition(".")
    cases = summary.get("cases", {})
    if case not in cases:
        raise StudyError(f"{key!r}: the run has no case {case!r} (it has {', '.join(cases)})")
    node: object = cases[case]
    if rest == "sequence":
        return event_sequence(node.get("events", []))
    if rest.startswith("count."):
        kind, _, joint = rest[len("count.") :].partition(".")
        events = node.get("events", [])
        if joint:
            n = int(joint.lstrip("q"))
            return sum(1 for e in events if e["kind"] == kind and e.get("joint") == n)
        return sum(1 for e in events if e["kind"] == kind)
    for step in rest.split("."):
        if not isinstance(node, dict) or step not in node:
            raise StudyError(f"{key!r}: the case's summary has no {step!r}")
        node = node[step]
    return node


def event_sequence(events: list[dict]) -> list[str]:
    """A case's events (summary.json's) in time order: ``KIND`` or ``KIND.qN``."""
    out = []
    for e in sorted(events, key=lambda e: e["time_s"]):
        out.append(e["kind"] + (f".q{e['joint']}" if e.get("joint") is not None else ""))
    return out


def order_missing(sequence: list[str], order: list[str]) -> int:
    """How many of ``order``'s events ``sequence`` lacks in that order (0: all of them,
    in order, other events between them allowed): the length of ``order`` less the
    longest common subsequence of the two."""
    row = [0] * (len(order) + 1)
    for token in sequence:
        prev = 0  # (the row before's value at j - 1)
        for j, want in enumerate(order, start=1):
            here = row[j]
            row[j] = prev + 1 if token == want else max(row[j], row[j - 1])
            prev = here
    return len(order) - row[-1]
