"""Scene files (``scenes/*.toml``) read into a frozen :class:`Scene`.

A scene names its robot file (relative to the scene file), the control settings, the
redundant axis, the event thresholds, and the path as segments of waypoints, each with
the time it becomes known to the program device (``arrive_s``).

A scene may start from another: ``base = "FILE"`` (relative to the scene) takes every
table of that scene and lets this one override it key by key; a key holding tables in an
array (``[[path.segment]]``, ``[[part]]``) or a value is replaced whole. The files the
base names (its robot, drive, part and calibration files) stay relative to the base.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from control.cycle import AxisScheme
from control.events import EventSettings
from control.indicators import Thresholds
from control.kinematics import check_config
from control.limits import JointLimits
from control.path import Waypoints
from twin.files.camera import CameraSettings, VisionSettings, load_camera, load_vision
from twin.files.robot import RobotDescription, load_robot
from twin.files.scene_data import movable_scene_data, scene_data
from twin.files.tables import (
    CellSettings,
    DivergenceSettings,
    PlacedPart,
    load_lockstep,
    load_parts,
    load_twin,
)
from twin.files.toml import Table

__all__ = [
    "CameraSettings",
    "CellSettings",
    "ControlSettings",
    "DivergenceSettings",
    "PlacedPart",
    "VisionSettings",
    "Scene",
    "Segment",
    "load_scene",
    "movable_scene_data",
    "scene_data",
]


@dataclass(frozen=True)
class ControlSettings:
    """Settings of the control cycle.

    Attributes:
        dt_s: Control period [s].
        tool_speed_m_s: Tool speed along the path [m/s].
        config: K, or None for the automatic choice at the first point.
        thresholds: J_ith per indicator.
        dq7_m: Block G's offset of the second IK solve [m].
        v7_m_s: Speed of q7 while the switch is on [m/s].
        deadband: Switch hysteresis on the margin (0: the paper's plain switch).
        speed_ramp_s: Time for the tool to reach its speed from rest at the start [s].
        path_accel_m_s2: The tool's acceleration limit, along and across the path: the
            program device slows where the path bends tightly
            (:class:`control.program_device.ProgramDevice`); None: the constant speed
            everywhere (the paper's).
        q7_mode: "relay" (the paper's, SPEC section 5) or "planned" (q7 planned ahead
            over the known path, the relay its guard: :mod:`control.q7_plan`): the
            system case's, unless ``twincell run --q7`` says otherwise.
        q7_accel_m_s2: The q7 drive's acceleration the plan keeps to [m/s^2] (default:
            full speed v7 in half a second).
        plan_nodes: The plan's q7 grid: about this many nodes over the range.
        plan_cap: The headroom below the thresholds the plan seeks (it counts no more;
            0: the thresholds themselves, the least travel).
        plan_reversal_m: A reversal of q7 (or a start from rest) counted as this much
            travel [m].
        plan_guard_margin: The guard takes over where a measured margin passes the
            plan's own there (or 0, where the plan's is below) by more than this.
        reversal_dwell_s: The relay's least time between two reversals of q7 [s]
            (:class:`control.relay.Relay`); default the q7 drive file's
            ``reversal_min_s``, else 0 (the paper's relay).
        direction_hysteresis: The relay keeps q7's direction unless m+ - m says the
            other way by more than this (0: none).
        relay_accel_m_s2: The relay's velocity reference changes at most this fast
            [m/s^2]; default the q7 drive file's ``accel_max_m_s2``, else 0 (none: a step
            to +-v7 in a period, the paper's).
        relay_slope_full: The relay's speed is v7 where |m+ - m| is at least this, and
            falls in proportion where the margin's slope is flatter (0: v7 always).
        arm_q7_lead_s: The arm's reference is solved at the q7 the axis will have this
            long after it is measured (the measured q7 plus the q7 velocity commanded
            last, times this): the time from the axis's measurement to the arm being
            where it was sent (the feedback's and the servo's latency). 0: at the
            measured q7, the paper's.
    """

    dt_s: float
    tool_speed_m_s: float
    config: tuple[int, int, int] | None
    thresholds: Thresholds
    dq7_m: float
    v7_m_s: float
    deadband: float
    speed_ramp_s: float = 0.0
    path_accel_m_s2: float | None = None
    q7_mode: str = "relay"
    q7_accel_m_s2: float = 0.0
    plan_nodes: int = 1000
    plan_cap: float = 0.0
    plan_reversal_m: float = 0.005
    plan_guard_margin: float = 0.02
    reversal_dwell_s: float = 0.0
    direction_hysteresis: float = 0.0
    relay_accel_m_s2: float = 0.0
    relay_slope_full: float = 0.0
    arm_q7_lead_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.q7_accel_m_s2 > 0:  # (the default: full speed in half a second)
            object.__setattr__(self, "q7_accel_m_s2", self.v7_m_s / 0.5)


Q7_MODES = ("relay", "planned")


@dataclass(frozen=True)
class Segment:
    """Waypoints that become known to the program device at ``arrive_s`` [s]."""

    arrive_s: float
    waypoints: Waypoints


@dataclass(frozen=True)
class Scene:
    """A cell: robot, redundant axis, control settings, path."""

    name: str
    description: str
    path: Path
    robot: RobotDescription
    control: ControlSettings
    axis: AxisScheme
    limits: JointLimits
    q7_start_m: float
    events: EventSettings
    segments: tuple[Segment, ...]
    twin: CellSettings | None = None
    part: PlacedPart | None = None  # the first of parts
    parts: tuple[PlacedPart, ...] = ()
    camera: CameraSettings | None = None
    vision: VisionSettings | None = None
    lockstep: DivergenceSettings | None = None
    tolerance_m: float = 0.0005  # [inspection] tolerance_mm: the report's pass or fail


def _unit(t: Table, key: str, v: list[float]) -> np.ndarray:
    arr = np.asarray(v)
    n = float(np.linalg.norm(arr))
    if abs(n - 1.0) > 1e-3:
        raise t.error(key, f"expected a unit vector (norm 1 within 1e-3), got norm {n:.6f}")
    return arr / n


def _load_segment(t: Table) -> Segment:
    arrive = t.number("arrive_s", 0.0)
    raw = t.raw("points", None)
    if not isinstance(raw, list) or not raw:
        raise t.error("points", "expected a non-empty list of {label, r_m, a, b} tables")
    r, a, b, labels = [], [], [], []
    for j, item in enumerate(raw):
        if not isinstance(item, dict):
            raise t.error(f"points[{j}]", "expected a table {label, r_m, a, b}")
        p = Table(t.path, item, f"{t.prefix}.points[{j}]")
        labels.append(p.string("label", ""))
        r.append(p.numbers("r_m", 3))
        aj = _unit(p, "a", p.numbers("a", 3))
        bj = _unit(p, "b", p.numbers("b", 3))
        if abs(float(aj @ bj)) > 1e-3:
            raise p.error("b", f"expected b orthogonal to a, got a . b = {float(aj @ bj):.6f}")
        bj = bj - (aj @ bj) * aj
        a.append(aj)
        b.append(bj / np.linalg.norm(bj))
        p.done()
    t.done()
    return Segment(arrive, Waypoints(np.array(r), np.array(a), np.array(b), tuple(labels)))


def _load_control(top: Table) -> ControlSettings:
    c = top.table("control")
    config_raw = c.raw("config", "auto")
    if config_raw == "auto":
        config = None
    else:
        try:
            config = check_config(config_raw)
        except ValueError as e:
            raise c.error("config", f'expected "auto" or [k1, k2, k3]: {e}') from e
    th = c.numbers("thresholds", 4)
    control = ControlSettings(
        dt_s=c.number("dt_s", positive=True),
        tool_speed_m_s=c.number("tool_speed_m_s", positive=True),
        config=config,
        thresholds=Thresholds(*th),
        dq7_m=c.number("dq7_m", positive=True),
        v7_m_s=c.number("v7_m_s", positive=True),
        deadband=c.number("deadband", 0.0),
        speed_ramp_s=c.number("speed_ramp_s", 0.0),
        path_accel_m_s2=(
            c.number("path_accel_m_s2", positive=True) if c.has("path_accel_m_s2") else None
        ),
        q7_mode=c.string("q7_mode", "relay"),
        q7_accel_m_s2=(c.number("q7_accel_m_s2", positive=True) if c.has("q7_accel_m_s2") else 0.0),
        plan_nodes=int(c.number("plan_nodes", 1000, positive=True)),
        plan_cap=c.number("plan_cap", 0.0),
        plan_reversal_m=c.number("plan_reversal_m", 0.005),
        plan_guard_margin=c.number("plan_guard_margin", 0.02),
        # (-1: not given, the q7 drive's own: _relay_for_drive)
        reversal_dwell_s=c.number("reversal_dwell_s", -1.0),
        direction_hysteresis=c.number("direction_hysteresis", 0.0),
        relay_accel_m_s2=c.number("relay_accel_m_s2", -1.0),
        relay_slope_full=c.number("relay_slope_full", 0.0),
        arm_q7_lead_s=c.number("arm_q7_lead_s", 0.0),
    )
    if control.q7_mode not in Q7_MODES:
        raise c.error("q7_mode", f"expected one of {', '.join(map(repr, Q7_MODES))}")
    if c.has("plan_nodes") and c.number("plan_nodes") != control.plan_nodes:
        raise c.error("plan_nodes", "expected a whole number of nodes")
    if not 10 <= control.plan_nodes <= 100000:
        raise c.error("plan_nodes", "expected 10 to 100000 nodes")
    for key in (
        "plan_cap",
        "plan_reversal_m",
        "plan_guard_margin",
        "direction_hysteresis",
        "relay_slope_full",
        "arm_q7_lead_s",
    ):
        if getattr(control, key) < 0:
            raise c.error(key, "expected a number >= 0")
    if control.speed_ramp_s < 0:
        raise c.error("speed_ramp_s", "expected a non-negative time [s]")
    if control.deadband < 0:
        raise c.error("deadband", "expected a non-negative number")
    for key in ("reversal_dwell_s", "relay_accel_m_s2"):
        if c.has(key) and getattr(control, key) < 0:
            raise c.error(key, "expected a number >= 0")
    c.done()
    return control


def _relay_for_drive(top: Table, control: ControlSettings, twin) -> ControlSettings:
    """The relay's dwell and acceleration the scene did not give: its q7 drive file's
    (none without one); a scene that asks the drive for more than its file allows (a
    shorter time between reversals, a faster change of speed) is refused, naming the
    key and the file."""
    drive = twin.q7_drive if twin is not None else None
    dwell, accel = control.reversal_dwell_s, control.relay_accel_m_s2
    if dwell < 0:
        dwell = drive.reversal_min_s if drive is not None else 0.0
    if accel < 0:
        accel = drive.reference_accel_m_s2 if drive is not None else 0.0
    if drive is not None:
        c = top.table("control")
        name = drive.path.name
        if dwell < drive.reversal_min_s:
            raise c.error(
                "reversal_dwell_s",
                f"{dwell:g} s is shorter than the belt's motor allows between reversals "
                f"(reversal_min_s = {drive.reversal_min_s:g} s in {name})",
            )
        most = drive.reference_accel_m_s2  # (the board's reference's: the belt's within)
        relay_accel = accel if accel > 0 else control.v7_m_s / control.dt_s
        if relay_accel > most * (1 + 1e-9):
            raise c.error(
                "relay_accel_m_s2",
                f"the relay's {relay_accel:g} m/s^2 (0: a step to v7 in one period) is more "
                f"than the belt's reference may take ({most:g} m/s^2, of accel_max_m_s2 in "
                f"{name})",
            )
        if control.q7_accel_m_s2 > most * (1 + 1e-9):
            raise c.error(
                "q7_accel_m_s2",
                f"{control.q7_accel_m_s2:g} m/s^2 is more than the belt's reference may take "
                f"({most:g} m/s^2, of accel_max_m_s2 in {name})",
            )
    return dataclasses.replace(control, reversal_dwell_s=dwell, relay_accel_m_s2=accel)


def _load_axis(top: Table) -> tuple[AxisScheme, float, float, float]:
    """The axis scheme, q7's range and its start [m]."""
    ax = top.table("axis")
    kind = ax.string("scheme")
    if kind not in ("rail", "conveyor"):
        raise ax.error("scheme", f'expected "rail" or "conveyor", got {kind!r}')
    direction = _unit(ax, "direction", ax.numbers("direction", 3))
    q7_min, q7_max = ax.number("q7_min_m"), ax.number("q7_max_m")
    if q7_max <= q7_min:
        raise ax.error("q7_max_m", f"expected above q7_min_m = {q7_min}")
    q7_start = ax.number("q7_start_m", 0.0)
    if not q7_min <= q7_start <= q7_max:
        raise ax.error("q7_start_m", f"expected inside [{q7_min}, {q7_max}]")
    origin = ax.numbers("path_origin_m", 3, [0.0, 0.0, 0.0])
    rpy = ax.numbers("path_rpy_deg", 3, [0.0, 0.0, 0.0])
    R = Rotation.from_euler("xyz", [math.radians(v) for v in rpy]).as_matrix()
    ax.done()
    axis = AxisScheme(
        kind=kind,
        direction=tuple(direction.tolist()),
        R_base_path=tuple(tuple(row) for row in R.tolist()),
        p_base_path_m=tuple(origin),
    )
    return axis, q7_min, q7_max, q7_start


def _load_events(top: Table) -> EventSettings:
    ev = top.table("events", required=False)
    events = EventSettings()
    if ev is None:
        return events
    events = EventSettings(
        jump_factor=ev.number("jump_factor", events.jump_factor, positive=True),
        shoulder_J2=ev.number("shoulder_J2", events.shoulder_J2),
        wrist_J3=ev.number("wrist_J3", events.wrist_J3),
        limit_tol_rad=ev.number("limit_tol_rad", events.limit_tol_rad, positive=True),
    )
    ev.done()
    return events


def _load_path(top: Table) -> tuple[Segment, ...]:
    p = top.table("path")
    raw_segments = p.raw("segment", None)
    if not isinstance(raw_segments, list) or not raw_segments:
        raise p.error("segment", "expected one or more [[path.segment]] tables")
    segments = tuple(
        _load_segment(Table(top.path, s, f"path.segment[{i}]")) for i, s in enumerate(raw_segments)
    )
    p.done()
    if any(b.arrive_s < a.arrive_s for a, b in zip(segments, segments[1:], strict=False)):
        raise p.error("segment", "arrive_s must not decrease from one segment to the next")
    if len(segments[0].waypoints.r) < 2:
        raise p.error("segment[0].points", "the first segment needs at least two points")
    return segments


def load_scene(path: Path) -> Scene:
    """Read a scene file; :class:`DataFileError` names the file and any bad key."""
    path = Path(path)
    top = Table(path, scene_data(path))
    name = top.string("name")
    description = top.string("description", "")
    robot_file = (path.parent / top.string("robot")).resolve()
    if not robot_file.is_file():
        raise top.error("robot", f"no robot file at {robot_file}")
    robot = load_robot(robot_file)
    control = _load_control(top)
    axis, q7_min, q7_max, q7_start = _load_axis(top)
    limits = JointLimits(robot.q_min_rad + (q7_min,), robot.q_max_rad + (q7_max,))
    events = _load_events(top)
    segments = _load_path(top)
    twin = load_twin(top, control.dt_s, path.parent)
    control = _relay_for_drive(top, control, twin)
    parts = load_parts(top, path.parent, on_belt=axis.kind == "conveyor")
    camera = load_camera(top, path.parent)
    vision = load_vision(top, parts, camera)
    lockstep = load_lockstep(top)
    tolerance_m = 0.0005
    insp = top.table("inspection", required=False)
    if insp is not None:
        tolerance_m = insp.number("tolerance_mm", 0.5, positive=True) / 1000.0
        insp.done()
    top.done()
    return Scene(
        name=name,
        description=description,
        path=path,
        robot=robot,
        control=control,
        axis=axis,
        limits=limits,
        q7_start_m=q7_start,
        events=events,
        segments=segments,
        twin=twin,
        part=parts[0] if parts else None,
        parts=parts,
        camera=camera,
        vision=vision,
        lockstep=lockstep,
        tolerance_m=tolerance_m,
    )
