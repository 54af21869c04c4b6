"""Scene files (``scenes/*.toml``) read into a frozen :class:`Scene`.

A scene names its robot file (relative to the scene file), the control settings, the
redundant axis, the event thresholds, and the path as segments of waypoints, each with
the time it becomes known to the program device (``arrive_s``).
"""

from __future__ import annotations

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
from twin.drives import DriveSettings
from twin.parts import Part, load_part
from twin.robot import RobotDescription, load_robot
from twin.tomlread import Table, read_toml
from vision.camera import CameraModel

__all__ = [
    "CameraSettings",
    "CellSettings",
    "ControlSettings",
    "PlacedPart",
    "VisionSettings",
    "Scene",
    "Segment",
    "load_scene",
]


@dataclass(frozen=True)
class PlacedPart:
    """The scene's part (``[part]``): its file and where its frame sits in the base frame
    at q7 = 0 (on a conveyor it rides with the belt).

    Attributes:
        part: The part.
        position_m: Origin of the part's frame [m].
        yaw_rad: Rotation of the part about z' [rad].
    """

    part: Part
    position_m: tuple[float, float, float]
    yaw_rad: float


@dataclass(frozen=True)
class VisionSettings:
    """The camera in the loop (``[vision]``): when the picture is taken and how the tool
    follows the part's contour.

    Attributes:
        capture_s: When the image is taken [s]; the path it gives arrives then.
        offset_m, pieces, tilt_deg, height_m, approach_m: See
            :class:`vision.toolpath.ToolPathSettings`.
    """

    capture_s: float
    offset_m: float = 0.0
    pieces: int = 39
    tilt_deg: float = 0.0
    height_m: float = 0.0
    approach_m: float = 0.05


@dataclass(frozen=True)
class CameraSettings:
    """The cell's camera (``[camera]``), a pinhole looking from ``position_m`` at
    ``target_m`` (base frame at q7 = 0), with its vertical field of view and image size.
    """

    position_m: tuple[float, float, float]
    target_m: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_deg: float
    width_px: int
    height_px: int
    K: tuple[tuple[float, ...], ...] | None = None
    dist: tuple[float, ...] | None = None

    def model(self) -> CameraModel:
        """The camera model: calibrated intrinsics when the scene names a calibration
        file (a real camera), else the ideal pinhole of the field of view (the twin's)."""
        ideal = CameraModel.look_at(
            self.position_m, self.target_m, self.up, self.fov_deg, (self.width_px, self.height_px)
        )
        if self.K is None:
            return ideal
        return CameraModel(
            np.asarray(self.K, dtype=float),
            np.asarray(self.dist, dtype=float),
            ideal.size_px,
            ideal.R_cell_cam,
            ideal.p_cell_cam_m,
        )


@dataclass(frozen=True)
class CellSettings:
    """What the twin needs beyond the control scene (``[drives]`` and ``[twin]``).

    Attributes:
        drives: The seven drives.
        axis_mass_kg: Mass moved by q7 besides the arm: the rail's carriage, or the
            conveyor's belt and part [kg].
        physics_dt_s: Physics period [s]; the drives are integrated at it.
    """

    drives: DriveSettings
    axis_mass_kg: float
    physics_dt_s: float = 0.001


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
    """

    dt_s: float
    tool_speed_m_s: float
    config: tuple[int, int, int] | None
    thresholds: Thresholds
    dq7_m: float
    v7_m_s: float
    deadband: float
    speed_ramp_s: float = 0.0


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
    part: PlacedPart | None = None
    camera: CameraSettings | None = None
    vision: VisionSettings | None = None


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


def load_scene(path: Path) -> Scene:
    """Read a scene file; :class:`DataFileError` names the file and any bad key."""
    path = Path(path)
    top = Table(path, read_toml(path))
    name = top.string("name")
    description = top.string("description", "")
    robot_file = (path.parent / top.string("robot")).resolve()
    if not robot_file.is_file():
        raise top.error("robot", f"no robot file at {robot_file}")
    robot = load_robot(robot_file)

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
    )
    if control.speed_ramp_s < 0:
        raise c.error("speed_ramp_s", "expected a non-negative time [s]")
    if control.deadband < 0:
        raise c.error("deadband", "expected a non-negative number")
    c.done()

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
    limits = JointLimits(robot.q_min_rad + (q7_min,), robot.q_max_rad + (q7_max,))

    ev = top.table("events", required=False)
    events = EventSettings()
    if ev is not None:
        events = EventSettings(
            jump_factor=ev.number("jump_factor", events.jump_factor, positive=True),
            shoulder_J2=ev.number("shoulder_J2", events.shoulder_J2),
            wrist_J3=ev.number("wrist_J3", events.wrist_J3),
            limit_tol_rad=ev.number("limit_tol_rad", events.limit_tol_rad, positive=True),
        )
        ev.done()

    p = top.table("path")
    raw_segments = p.raw("segment", None)
    if not isinstance(raw_segments, list) or not raw_segments:
        raise p.error("segment", "expected one or more [[path.segment]] tables")
    segments = tuple(
        _load_segment(Table(path, s, f"path.segment[{i}]")) for i, s in enumerate(raw_segments)
    )
    p.done()
    if any(b.arrive_s < a.arrive_s for a, b in zip(segments, segments[1:], strict=False)):
        raise p.error("segment", "arrive_s must not decrease from one segment to the next")
    if len(segments[0].waypoints.r) < 2:
        raise p.error("segment[0].points", "the first segment needs at least two points")
    twin = _load_twin(top, control.dt_s)
    placed = camera = None
    pt = top.table("part", required=False)
    if pt is not None:
        part_file = (path.parent / pt.string("file")).resolve()
        if not part_file.is_file():
            raise pt.error("file", f"no part file at {part_file}")
        placed = PlacedPart(
            load_part(part_file),
            tuple(pt.numbers("position_m", 3)),
            math.radians(pt.number("yaw_deg", 0.0)),
        )
        pt.done()
    cam = top.table("camera", required=False)
    if cam is not None:
        size = cam.numbers("size_px", 2)
        if any(v < 16 or v != int(v) for v in size):
            raise cam.error("size_px", f"expected two whole numbers of at least 16, got {size}")
        fov = cam.number("fov_deg", positive=True)
        if fov >= 170:
            raise cam.error("fov_deg", "expected a field of view below 170 deg")
        K = dist = None
        if cam.raw("calibration", None) is not None:
            K, dist = _load_calibration(cam, path.parent, (int(size[0]), int(size[1])))
        camera = CameraSettings(
            tuple(cam.numbers("position_m", 3)),
            tuple(cam.numbers("target_m", 3)),
            tuple(cam.numbers("up", 3, [0.0, 1.0, 0.0])),
            fov,
            int(size[0]),
            int(size[1]),
            K,
            dist,
        )
        cam.done()
    vision = None
    vt = top.table("vision", required=False)
    if vt is not None:
        if placed is None or camera is None:
            raise vt.error("", "a camera-made path needs the scene's [part] and [camera]")
        pieces = vt.number("pieces", 39)
        if pieces < 4 or pieces != int(pieces):
            raise vt.error("pieces", f"expected a whole number of at least 4, got {pieces}")
        vision = VisionSettings(
            capture_s=vt.number("capture_s", 0.0),
            offset_m=vt.number("offset_mm", 0.0) / 1000.0,
            pieces=int(pieces),
            tilt_deg=vt.number("tilt_deg", 0.0),
            height_m=vt.number("height_mm", 0.0) / 1000.0,
            approach_m=vt.number("approach_mm", 50.0) / 1000.0,
        )
        vt.done()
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
        part=placed,
        camera=camera,
        vision=vision,
    )


def _load_calibration(
    cam: Table, folder: Path, size: tuple[int, int]
) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """K and distortion from the calibration file the scene's camera names."""
    file = (folder / cam.string("calibration")).resolve()
    if not file.is_file():
        raise cam.error("calibration", f"no calibration file at {file}")
    t = Table(file, read_toml(file))
    K = t.raw("K", None)
    if not (
        isinstance(K, list) and len(K) == 3 and all(isinstance(r, list) and len(r) == 3 for r in K)
    ):
        raise t.error("K", "expected a 3 x 3 matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
    dist = t.numbers("dist", 5)
    calib_size = tuple(int(v) for v in t.numbers("size_px", 2))
    t.number("rms_px", 0.0)
    t.number("images", 0.0)
    t.done()
    if calib_size != size:
        raise cam.error(
            "calibration",
            f"{file.name} is for {calib_size[0]} x {calib_size[1]} px images, the camera "
            f"gives {size[0]} x {size[1]} px; calibrate in this camera mode",
        )
    return tuple(tuple(float(v) for v in row) for row in K), tuple(dist)


def _load_twin(top: Table, dt_s: float) -> CellSettings | None:
    d = top.table("drives", required=False)
    if d is None:
        return None
    vectors = {}
    keys = ("R_ohm", "L_H", "K_M_Nm_A", "K_w_Vs_rad", "J_E_kg_m2", "viscous", "coulomb")
    for key in (*keys, "omega_rad_s"):
        vectors[key] = tuple(d.numbers(key, 7))
    scalars = {}
    for key in ("gear_ratio", "amp_gain", "supply_V", "axis_radius_m", "zeta"):
        scalars[key] = d.number(key, positive=True)
    try:
        drives = DriveSettings(**vectors, **scalars, ki_per_s3=d.number("ki_per_s3", 0.0))
    except ValueError as e:
        raise d.error(getattr(e, "name", ""), str(e)) from e
    d.done()
    t = top.table("twin", required=False)
    mass, physics_dt = 0.0, dt_s
    if t is not None:
        mass = t.number("axis_mass_kg", 0.0)
        physics_dt = t.number("physics_dt_s", dt_s, positive=True)
        t.done()
    ratio = dt_s / physics_dt
    if abs(ratio - round(ratio)) > 1e-9:
        raise top.error(
            "twin.physics_dt_s", f"expected the control period {dt_s} s over a whole number"
        )
    return CellSettings(drives, mass, physics_dt)
