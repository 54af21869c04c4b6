"""The twin's tables of a scene file: the drives (``[drives]``, ``[twin]``), the parts
(``[part]``, ``[[part]]``) and the lockstep's divergence limits (``[lockstep]``), read
into frozen dataclasses (the camera's tables: :mod:`twin.files.camera`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from control.errors import TwincellError
from hardware.conveyor_drive import ConveyorDrive, load_conveyor_drive
from twin.files.drawing import PartCheck, load_check, part_from_drawing
from twin.files.drives import DriveSettings, ModelMismatch
from twin.files.part import Part, load_part
from twin.files.toml import Table
from vision.toolpath import TILT_MODES

__all__ = [
    "CellSettings",
    "DivergenceSettings",
    "PlacedPart",
    "load_lockstep",
    "load_parts",
    "load_twin",
]


@dataclass(frozen=True)
class PlacedPart:
    """One of the scene's parts (``[part]``, or each ``[[part]]``): its file, where it is
    put, and when.

    Attributes:
        part: The part.
        position_m: Origin of the part's frame when it arrives, in the base frame at
            q7 = 0 [m]: on a table beside a rail it stays there; on a conveyor it is put
            there (under the camera) whatever the belt's q7, and rides the belt after.
        yaw_rad: Rotation of the part about z' [rad].
        arrive_s: When it is put in its place [s]; it is taken away when the next part
            arrives (the production chain: one part in the cell at a time).
        tool: This part's own values of ``[vision]``'s ``tilt_deg``, ``tilt_mode``,
            ``tilt_azimuth_deg``, ``b_azimuth_deg``, ``turn_m`` and ``start_near_m`` (its
            program: how the tool meets this part), as (key, value) pairs; the rest come
            from ``[vision]``.
        check: Its drawing and how it is judged against it
            (:class:`twin.files.drawing.PartCheck`), or None.
    """

    part: Part
    position_m: tuple[float, float, float]
    yaw_rad: float
    arrive_s: float = 0.0
    tool: tuple[tuple[str, object], ...] = ()
    check: PartCheck | None = None


@dataclass(frozen=True)
class CellSettings:
    """What the twin needs beyond the control scene (``[drives]`` and ``[twin]``).

    Attributes:
        drives: The seven drives.
        axis_mass_kg: Mass moved by q7 besides the arm: the rail's carriage, or the
            conveyor's belt and part [kg].
        physics_dt_s: Physics period [s]; the drives are integrated at it.
        q7_drive: The conveyor drive file q7's numbers came from (``[drives] q7_drive``),
            or None.
        mismatch: How the twin's bodies differ from what its controllers are told
            (``[twin.mismatch]``); None: the exact model.
    """

    drives: DriveSettings
    axis_mass_kg: float
    physics_dt_s: float = 0.001
    q7_drive: ConveyorDrive | None = None
    mismatch: ModelMismatch | None = None


@dataclass(frozen=True)
class DivergenceSettings:
    """Thresholds of the divergence monitor (robot and conveyor against the twin).

    Attributes:
        warn_rad, stop_rad: Largest joint difference that warns, that stops [rad].
        warn_tcp_m, stop_tcp_m: TCP distance between their kinematics that warns, stops [m].
        bring_speed_frac: Fraction of the joints' speeds used to reach the path's start.
        warn_q7_m, stop_q7_m: Distance between the conveyor board's q7 and the twin's
            that warns, that stops [m].
        stop_frozen_q7_m: The board's count unchanged while the twin's belt moves this
            far stops the motion (a jammed belt, a cut encoder) [m]; default 0.3 mm, six of
            the E38S6's counts on the belt's drum (52 um each).
        accel_time_s: The commands sent (to the robot and to the twin alike) reach a
            joint's full speed from rest in no less than this [s]: the acceleration limit
            of the reference shaping and of every stop.
        stop_controller_misses: Communications the controller reports it could not make
            (the rises of its TCount) that stop the motion when they come within
            ``miss_window_s`` of each other; each one warns.
        miss_window_s: The time within which ``stop_controller_misses`` missed
            communications stop the motion [s]; default 2 s (10 in 282 periods: a
            controller losing one cycle in 28 or more, a sustained fault). A count over the
            whole run would end any job long enough on a sound PC, and the drivers in the
            field give up only after about 100 in a row (SPEC section 8).
        feedback_lag_periods: The robot's feedback reports the arm as the twin had it this
            many periods before the twin's state it is compared in the same period (the
            controller's reply gives the arm when the command came, its servo follows a
            period after): the robot is compared with the twin as it was then.
        wrist_deg: Below this |q5| (the wrist's singular pose) q4 and q6 are judged by the
            tool's pose (TCP and orientation), not as joints.
        stop_stuck_periods: A joint's feedback unchanged for this many periods in a row
            while the twin's joint moves stops the motion.
        stop_late_periods: The feedback older than its lag by two periods or more, in this
            many periods in a row while the joints move, stops the motion.
        belt_home_q7_m: Where the conveyor's home switch is, as a q7 [m]: the board
            homes on it before each run and the belt is moved to the start. None (no
            switch): the belt's position at the start is taken as the scene's q7 start,
            which the operator makes true.
    """

    warn_rad: float = 0.005
    stop_rad: float = 0.03
    warn_tcp_m: float = 0.002
    stop_tcp_m: float = 0.01
    bring_speed_frac: float = 0.2
    warn_q7_m: float = 0.001
    stop_q7_m: float = 0.005
    accel_time_s: float = 0.2
    stop_controller_misses: int = 10
    miss_window_s: float = 2.0
    feedback_lag_periods: int = 1
    wrist_deg: float = 15.0
    stop_stuck_periods: int = 10
    stop_late_periods: int = 10
    belt_home_q7_m: float | None = None
    stop_frozen_q7_m: float = 0.0003


def load_lockstep(top: Table) -> DivergenceSettings | None:
    t = top.table("lockstep", required=False)
    if t is None:
        return None
    d = DivergenceSettings()
    out = DivergenceSettings(
        warn_rad=math.radians(t.number("warn_deg", math.degrees(d.warn_rad), positive=True)),
        stop_rad=math.radians(t.number("stop_deg", math.degrees(d.stop_rad), positive=True)),
        warn_tcp_m=t.number("warn_tcp_mm", d.warn_tcp_m * 1000.0, positive=True) / 1000.0,
        stop_tcp_m=t.number("stop_tcp_mm", d.stop_tcp_m * 1000.0, positive=True) / 1000.0,
        bring_speed_frac=t.number("bring_speed_frac", d.bring_speed_frac, positive=True),
        warn_q7_m=t.number("warn_q7_mm", d.warn_q7_m * 1000.0, positive=True) / 1000.0,
        stop_q7_m=t.number("stop_q7_mm", d.stop_q7_m * 1000.0, positive=True) / 1000.0,
        accel_time_s=t.number("accel_time_s", d.accel_time_s, positive=True),
        stop_controller_misses=int(
            t.number("stop_controller_misses", d.stop_controller_misses, positive=True)
        ),
        miss_window_s=t.number("miss_window_s", d.miss_window_s, positive=True),
        feedback_lag_periods=int(t.number("feedback_lag_periods", d.feedback_lag_periods)),
        wrist_deg=t.number("wrist_deg", d.wrist_deg, positive=True),
        stop_stuck_periods=int(t.number("stop_stuck_periods", d.stop_stuck_periods, positive=True)),
        stop_late_periods=int(t.number("stop_late_periods", d.stop_late_periods, positive=True)),
        belt_home_q7_m=(t.number("belt_home_q7_mm") / 1000.0 if t.has("belt_home_q7_mm") else None),
        stop_frozen_q7_m=t.number("stop_frozen_q7_mm", d.stop_frozen_q7_m * 1000.0, positive=True)
        / 1000.0,
    )
    if (
        out.stop_rad <= out.warn_rad
        or out.stop_tcp_m <= out.warn_tcp_m
        or out.stop_q7_m <= out.warn_q7_m
    ):
        raise t.error("", "expected the stop thresholds above the warning ones")
    if out.feedback_lag_periods < 0 or out.feedback_lag_periods > 10:
        raise t.error("feedback_lag_periods", "expected a whole number of periods, 0 to 10")
    if out.wrist_deg >= 90.0:
        raise t.error("wrist_deg", "expected an angle under 90 deg")
    if out.bring_speed_frac > 1.0:
        raise t.error("bring_speed_frac", "expected a fraction of the joints' speeds, at most 1")
    t.done()
    return out


def load_parts(top: Table, folder: Path, on_belt: bool = False) -> tuple[PlacedPart, ...]:
    """``[part]`` (one part) or ``[[part]]`` (several, one after another); ``on_belt``:
    they lie on a conveyor's belt, whose top is the first part's bottom."""
    raw = top.raw("part", None)
    if raw is None:
        return ()
    if isinstance(raw, dict):
        tables = [Table(top.path, raw, "part")]
    elif isinstance(raw, list) and raw and all(isinstance(t, dict) for t in raw):
        tables = [Table(top.path, t, f"part[{i}]") for i, t in enumerate(raw)]
    else:
        raise top.error("part", "expected a [part] table or [[part]] tables")
    parts = []
    for pt in tables:
        if pt.has("file") or not pt.has("drawing"):
            part_file = (folder / pt.string("file")).resolve()
            if not part_file.is_file():
                raise pt.error("file", f"no part file at {part_file}")
            part = load_part(part_file)
        else:  # the part is its drawing
            part = part_from_drawing(pt, folder)
        check = load_check(pt, folder, part)
        arrive = pt.number("arrive_s", 0.0)
        if arrive < 0 or (parts and arrive <= parts[-1].arrive_s):
            raise pt.error("arrive_s", "expected arrival times from 0 on, each after the last")
        tool = []
        for key in ("tilt_deg", "tilt_azimuth_deg", "b_azimuth_deg"):
            if pt.has(key):
                tool.append((key, pt.number(key)))
        if pt.has("tilt_mode"):
            tool.append(("tilt_mode", pt.choice("tilt_mode", TILT_MODES)))
        if pt.has("turn_mm"):
            turn = pt.number("turn_mm")
            if turn < 0:
                raise pt.error("turn_mm", f"expected 0 or more, got {turn:g}")
            tool.append(("turn_m", turn / 1000.0))
        if pt.has("start_near_mm"):
            tool.append(("start_near_m", tuple(v / 1000.0 for v in pt.numbers("start_near_mm", 2))))
        position = tuple(pt.numbers("position_m", 3))
        if on_belt and parts and abs(position[2] - parts[0].position_m[2]) > 1e-4:
            # the belt is made with its top at the first part's bottom
            raise pt.error(
                "position_m",
                f"the part's bottom at z = {position[2] * 1000.0:.1f} mm is not on the belt's "
                f"top, {parts[0].position_m[2] * 1000.0:.1f} mm (the first part's bottom)",
            )
        parts.append(
            PlacedPart(
                part,
                position,
                math.radians(pt.number("yaw_deg", 0.0)),
                arrive,
                tuple(tool),
                check,
            )
        )
        pt.done()
    return tuple(parts)


_Q7_FROM_DRIVE = {
    "R_ohm": "R_ohm",
    "L_H": "L_H",
    "K_M_Nm_A": "K_M_Nm_A",
    "K_w_Vs_rad": "K_w_Vs_rad",
    "J_E_kg_m2": "J_E_kg_m2",
    "viscous": "viscous_N_s_m",
    "coulomb": "coulomb_N",
}
"""[drives] vectors whose q7 entry comes from a ``q7_drive`` file, and its key there."""


def _load_q7_drive(d: Table, folder: Path) -> ConveyorDrive | None:
    """The ``q7_drive`` file [drives] names (None without one)."""
    if not d.has("q7_drive"):
        return None
    file = (folder / d.string("q7_drive")).resolve()
    if not file.is_file():
        raise d.error("q7_drive", f"no drive file at {file}")
    try:
        return load_conveyor_drive(file)
    except TwincellError as e:
        raise d.error("q7_drive", str(e)) from e


def _load_q7_pi(d: Table) -> tuple[float, float] | None:
    if d.raw("q7_pi", None) is None:
        return None
    kp, ki = d.numbers("q7_pi", 2)
    if kp <= 0 or ki < 0:
        raise d.error("q7_pi", f"expected [kp > 0, kI >= 0], got {[kp, ki]}")
    return (kp, ki)


def load_twin(top: Table, dt_s: float, folder: Path) -> CellSettings | None:
    """``[drives]`` and ``[twin]``. With ``q7_drive = FILE`` (a conveyor drive,
    ``scenes/drives/``), q7's motor, friction, drum radius and PI come from that file:
    the motor and friction vectors then list q1..q6 only, and ``axis_radius_m`` and
    ``q7_pi`` are not given."""
    d = top.table("drives", required=False)
    if d is None:
        return None
    q7 = _load_q7_drive(d, folder)
    vectors = {}
    for key in _Q7_FROM_DRIVE:
        if q7 is None:
            vectors[key] = tuple(d.numbers(key, 7))
        else:
            vectors[key] = (*d.numbers(key, 6), getattr(q7, _Q7_FROM_DRIVE[key]))
    vectors["omega_rad_s"] = tuple(d.numbers("omega_rad_s", 7))
    scalars = {}
    for key in ("gear_ratio", "amp_gain", "supply_V", "zeta"):
        scalars[key] = d.number(key, positive=True)
    if q7 is None:
        scalars["axis_radius_m"] = d.number("axis_radius_m", positive=True)
        q7_pi = _load_q7_pi(d)
    else:
        for key in ("axis_radius_m", "q7_pi"):
            if d.has(key):
                raise d.error(key, f"given by q7_drive ({q7.path.name}); remove it here")
        if q7.gear_ratio != scalars["gear_ratio"]:
            raise d.error(
                "q7_drive",
                f"its gear_ratio {q7.gear_ratio} differs from gear_ratio "
                f"{scalars['gear_ratio']} here (the twin's drives share one)",
            )
        scalars["axis_radius_m"] = q7.drum_radius_m
        q7_pi = (q7.kp_V_m, q7.ki_V_m_s)
    dflt = DriveSettings.__dataclass_fields__
    try:
        drives = DriveSettings(
            **vectors,
            **scalars,
            ki_per_s3=d.number("ki_per_s3", 0.0),
            q7_pi=q7_pi,
            controller=d.string("controller", dflt["controller"].default),
            J_nom_kg_m2=tuple(d.numbers("J_nom_kg_m2", 7, list(dflt["J_nom_kg_m2"].default))),
            observer_rad_s=d.number("observer_rad_s", dflt["observer_rad_s"].default),
        )
    except ValueError as e:
        raise d.error(getattr(e, "name", ""), str(e)) from e
    d.done()
    t = top.table("twin", required=False)
    mass, physics_dt = 0.0, dt_s
    mismatch = None
    if t is not None:
        mass = t.number("axis_mass_kg", 0.0)
        physics_dt = t.number("physics_dt_s", dt_s, positive=True)
        mismatch = _load_mismatch(t)
        t.done()
    ratio = dt_s / physics_dt
    if abs(ratio - round(ratio)) > 1e-9:
        raise top.error(
            "twin.physics_dt_s", f"expected the control period {dt_s} s over a whole number"
        )
    return CellSettings(drives, mass, physics_dt, q7, mismatch)


def _load_mismatch(twin: Table) -> ModelMismatch | None:
    m = twin.table("mismatch", required=False)
    if m is None:
        return None
    d = ModelMismatch()
    try:
        out = ModelMismatch(
            seed=int(m.number("seed", d.seed)),
            mass_frac=m.number("mass_frac", d.mass_frac),
            inertia_frac=m.number("inertia_frac", d.inertia_frac),
            friction_range=tuple(m.numbers("friction_range", 2, list(d.friction_range))),
            payload_max_kg=m.number("payload_max_kg", d.payload_max_kg),
            resistance_frac=m.number("resistance_frac", d.resistance_frac),
        )
    except ValueError as e:
        raise m.error(getattr(e, "name", ""), str(e)) from e
    m.done()
    return out
