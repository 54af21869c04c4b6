"""A study file (``scenes/studies/*.toml``), read and checked before any trial runs.

::

    name = "layout"
    scene = "../rv2fb_cell.toml"     # the base scene, relative to the study file
    mode = "kinematic"               # or "dynamic"
    sampler = "tpe"                  # grid, random, tpe; nsga2 with two objectives
    trials = 200
    batch = 4                        # trials asked at once (the results do not depend
    seed = 1                         #   on how many workers ran them)
    keep = "best"                    # run folders kept: best, all, none
    reports = false                  # each trial's report drawn (the best's is, anyway)

    [[param]]
    key = "part[0].yaw_deg"
    range = [140.0, 160.0]           # or choices = [...]; step = 0.5 (optional)

    [[objective]]
    key = "system.D_part_max_mm"
    direction = "minimize"

    [[constraint]]
    key = "held.count.joint_limit.q4"
    min = 2                          # or max, equals

    [[constraint]]
    key = "held.sequence"            # the case's events in time order
    order = ["joint_limit.q4", "wrist_singularity", "boundary"]   # these, in this order

A key the scene does not have, a range the scene reader refuses at either end, an
objective or constraint no summary has: a :class:`StudyError` before any trial.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

import tomli_w

from twin import CaseResult
from twin.campaigns.studies.keys import StudyError, get_key, order_missing, with_values
from twin.files.scene import load_scene, movable_scene_data
from twin.files.toml import DataFileError, Table, read_toml

__all__ = ["Constraint", "Objective", "Param", "Study", "load_study", "scene_values", "scene_with"]

SAMPLERS = ("grid", "random", "tpe", "nsga2")
MODES = ("kinematic", "dynamic")
KEEP = ("best", "all", "none")


@dataclass(frozen=True)
class Param:
    """A scene key varied: in ``[lo, hi]`` (``step`` None: continuous) or ``choices``;
    or, with ``shift``, an amount in ``[lo, hi]`` added to each of those scene keys (the
    parts, the camera and the belt moved together: ``key`` is then the param's name);
    or, with ``same``, one value written to each of those keys (the camera right over
    the part wherever it lies: a study that does not depend on the base scene's values
    of them, so the scene that takes its best is still its base)."""

    key: str
    lo: float | None = None
    hi: float | None = None
    step: float | None = None
    choices: tuple | None = None
    shift: tuple[str, ...] | None = None
    same: tuple[str, ...] | None = None

    @property
    def keys(self) -> tuple[str, ...]:
        """The scene keys the param writes."""
        return self.shift or self.same or (self.key,)


@dataclass(frozen=True)
class Objective:
    key: str
    direction: str = "minimize"


@dataclass(frozen=True)
class Constraint:
    """A summary key held within ``min``/``max`` or equal to ``equals``; or, for a
    ``sequence``, events found in the ``order`` given."""

    key: str
    min: float | None = None
    max: float | None = None
    equals: object = None
    order: tuple[str, ...] | None = None

    @property
    def name(self) -> str:
        """Its name among the trial's constraints (a key may have two orders)."""
        return self.key if self.order is None else f"{self.key} in order {' '.join(self.order)}"

    def violation(self, value: object) -> float:
        """0 where met, else how far out (a missing figure: 1; an order: the events of
        it not found in it)."""
        if self.order is not None:
            return float(order_missing(list(value or []), list(self.order)))
        if self.equals is not None:
            return 0.0 if value == self.equals else 1.0
        if value is None or isinstance(value, bool) and (self.min or self.max):
            return 1.0
        v = float(value)
        out = 0.0
        if self.min is not None and v < self.min:
            out = max(out, self.min - v)
        if self.max is not None and v > self.max:
            out = max(out, v - self.max)
        return out


@dataclass(frozen=True)
class Study:
    """A study, as its file says."""

    path: Path
    name: str
    scene: Path
    mode: str
    sampler: str
    trials: int
    batch: int
    seed: int
    keep: str
    params: tuple[Param, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    base: dict = dataclasses.field(repr=False, default_factory=dict)
    reports: bool = False  # each trial's figures and report.html drawn


def scene_values(study: Study, values: dict[str, object]) -> dict[str, object]:
    """A trial's values (by param) as scene keys and the values they take: a shift's
    amount added to each of its keys' base values, a ``same`` value to each of its keys."""
    out: dict[str, object] = {}
    params = {p.key: p for p in study.params}
    for key, v in values.items():
        p = params.get(key)
        if p is not None and p.shift is not None:
            for k in p.shift:
                out[k] = round(float(get_key(study.base, k)) + float(v), 12)
        elif p is not None and p.same is not None:
            out.update(dict.fromkeys(p.same, v))
        else:
            out[key] = v
    return out


def scene_with(study: Study, values: dict[str, object]) -> dict:
    """The base scene's tables with the study's values set (files named absolutely)."""
    return with_values(study.base, scene_values(study, values))


def write_scene(data: dict, path: Path, header: str = "") -> Path:
    text = "".join(f"# {line}\n" for line in header.splitlines()) + tomli_w.dumps(data)
    Path(path).write_text(text, encoding="utf-8")
    return Path(path)


def _summary_fields() -> set[str]:
    return set(CaseResult("system").summary()) | {"count", "sequence", "lockstep", "recording"}


def _check_summary_key(path: Path, what: str, key: str) -> None:
    case, _, field = key.partition(".")
    head = field.split(".")[0]
    if case not in ("held", "system", "planned") or head not in _summary_fields():
        raise StudyError(
            f"{path}: {what} {key!r}: expected CASE.FIGURE, CASE one of held, system, "
            "planned, FIGURE a key of its summary.json (D_part_max_mm, completed, "
            "q7.travel_m, indicators_max.J3, ...), count.KIND[.qN] or sequence"
        )


def load_study(path: Path) -> Study:
    path = Path(path)
    top = Table(path, read_toml(path))
    scene = (path.parent / top.string("scene")).resolve()
    if not scene.is_file():
        raise StudyError(f"{path}: scene: no scene file at {scene}")
    mode, sampler, keep = (
        top.string("mode", "kinematic"),
        top.string("sampler", "tpe"),
        top.string("keep", "best"),
    )
    for key, v, allowed in (
        ("mode", mode, MODES),
        ("sampler", sampler, SAMPLERS),
        ("keep", keep, KEEP),
    ):
        if v not in allowed:
            raise top.error(key, f"expected one of {', '.join(allowed)}, got {v!r}")
    trials, batch = int(top.number("trials", 20)), int(top.number("batch", 4))
    if trials < 1 or batch < 1:
        raise top.error("trials", "trials and batch must be 1 or more")
    params = [_param(path, i, raw) for i, raw in enumerate(top.raw("param", []))]
    if not params:
        raise top.error("param", "a study varies at least one scene key: add [[param]]")
    objectives = []
    for i, raw in enumerate(top.raw("objective", [])):
        t = Table(path, raw, f"objective[{i}]")
        o = Objective(t.string("key"), t.string("direction", "minimize"))
        if o.direction not in ("minimize", "maximize"):
            raise t.error("direction", f"expected minimize or maximize, got {o.direction!r}")
        t.done()
        _check_summary_key(path, "objective", o.key)
        objectives.append(o)
    if not 1 <= len(objectives) <= 2:
        raise top.error("objective", "a study has one or two [[objective]] tables")
    if sampler == "nsga2" and len(objectives) != 2:
        raise top.error("sampler", "nsga2 is for two objectives")
    if sampler == "grid" and any(p.choices is None and p.step is None for p in params):
        raise top.error("sampler", "a grid needs every range's step (or choices)")
    constraints = [_constraint(path, i, raw) for i, raw in enumerate(top.raw("constraint", []))]
    study = Study(
        path,
        top.string("name", path.stem),
        scene,
        mode,
        sampler,
        trials,
        batch,
        int(top.number("seed", 0)),
        keep,
        tuple(params),
        tuple(objectives),
        tuple(constraints),
        movable_scene_data(scene),
        top.boolean("reports", False),
    )
    top.done()
    _check_params(study)
    return study


def _param(path: Path, i: int, raw) -> Param:
    """The study's ``[[param]]`` number ``i``: a key and its range or choices, or a
    shift or a same over several keys."""
    t = Table(path, raw, f"param[{i}]")
    shift = tuple(str(k) for k in t.raw("shift")) if t.has("shift") else None
    same = tuple(str(k) for k in t.raw("same")) if t.has("same") else None
    key = t.string("name") if shift is not None or same is not None else t.string("key")
    if shift is not None and (t.has("key") or t.has("choices") or same or not shift):
        raise t.error("shift", "a shift has a name, its keys and a range (no key, no choices)")
    if same is not None and (t.has("key") or not same):
        raise t.error("same", "a same has a name and its keys (no key)")
    if t.has("choices"):
        p = Param(key, choices=tuple(t.raw("choices")), same=same)
    else:
        lo, hi = t.numbers("range", 2)
        if not lo < hi:
            raise t.error("range", f"expected [low, high] with low < high, got {[lo, hi]}")
        step = t.number("step", positive=True) if t.has("step") else None
        p = Param(key, lo, hi, step, shift=shift, same=same)
    t.done()
    return p


def _constraint(path: Path, i: int, raw) -> Constraint:
    """The study's ``[[constraint]]`` number ``i``: a summary key and its bounds, value
    or order."""
    t = Table(path, raw, f"constraint[{i}]")
    c = Constraint(
        t.string("key"),
        t.number("min") if t.has("min") else None,
        t.number("max") if t.has("max") else None,
        t.raw("equals") if t.has("equals") else None,
        tuple(_order(t)) if t.has("order") else None,
    )
    t.done()
    if (c.order is not None) != c.key.endswith(".sequence"):
        raise t.error("order", "an order is for a CASE.sequence key, and a sequence needs an order")
    _check_summary_key(path, "constraint", c.key)
    return c


def _order(t: Table) -> list[str]:
    """A constraint's ``order``: event kinds (``KIND`` or ``KIND.qN``), checked."""
    from control.events import EVENT_KINDS

    order = t.raw("order")
    kinds = (*EVENT_KINDS, "part_mismatch", "narrow_feature")
    if not isinstance(order, list) or not order:
        raise t.error(
            "order", 'expected a list of event kinds, e.g. ["joint_limit.q4", "boundary"]'
        )
    for token in order:
        kind, _, joint = str(token).partition(".")
        if kind not in kinds or joint and joint not in {f"q{i}" for i in range(1, 8)}:
            raise t.error(
                "order", f"{token!r}: expected KIND or KIND.qN, KIND one of {', '.join(kinds)}"
            )
    return [str(x) for x in order]


def _check_params(study: Study) -> None:
    """Every key the scene has, and the scene reader takes each end of every range."""
    for p in study.params:
        for key in p.keys:
            try:
                value = get_key(study.base, key)
            except StudyError as e:
                raise StudyError(f"{study.path}: param {e}") from None
            if p.shift is not None and not isinstance(value, (int, float)):
                raise StudyError(f"{study.path}: param {p.key}: shift {key!r} is not a number")
    with tempfile.TemporaryDirectory() as tmp:
        for p in study.params:
            for v in p.choices if p.choices is not None else (p.lo, p.hi):
                file = write_scene(scene_with(study, {p.key: v}), Path(tmp) / "check.toml")
                try:
                    load_scene(file)
                except DataFileError as e:
                    raise StudyError(
                        f"{study.path}: param {p.key} = {v!r}: the scene reader refuses it: "
                        f"{e.key}: {str(e).split(': ', 2)[-1]}"
                    ) from None
