"""The twin's tables of a scene file: the drives (``[drives]``, ``[twin]``), the part
(``[part]``), the camera (``[camera]``, with an optional calibration file) and the
camera in the loop (``[vision]``), read into frozen dataclasses."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from control.errors import TwincellError
from hardware.conveyor_drive import ConveyorDrive, load_conveyor_drive
from twin.files.drives import DriveSettings, ModelMismatch
from twin.files.part import Part, load_part
from twin.files.toml import Table, read_toml
from vision.arrival import ArrivalSettings
from vision.camera import CameraModel
from vision.toolpath import B_MODES

__all__ = [
    "CameraSettings",
    "CellSettings",
    "DivergenceSettings",
    "PlacedPart",
    "VisionSettings",
    "load_camera",
    "load_lockstep",
    "load_parts",
    "load_twin",
    "load_vision",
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
        tool: This part's own values of ``[vision]``'s ``tilt_deg``, ``b_azimuth_deg``,
            ``turn_m`` and ``start_near_m`` (its program: how the tool meets this part), as
            (key, value) pairs; the rest come from ``[vision]``.
    """

    part: Part
    position_m: tuple[float, float, float]
    yaw_rad: float
    arrive_s: float = 0.0
    tool: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class VisionSettings:
    """The camera in the loop (``[vision]``): when the picture is taken and how the tool
    follows the part's contour.

    Attributes:
        capture_s: When the image is taken, after the part's arrival [s]; the path it
            gives arrives then.
        offset_m, pieces, path_tolerance_m, tilt_deg, height_m, approach_m, b_mode,
            b_azimuth_deg, start_near_m, turn_m: See :class:`vision.toolpath.ToolPathSettings`
            (``pieces`` None: as few as keep the path within the tolerance).
        arrival: When a part a real camera sees counts as arrived (``arrive_frames``,
            ``arrive_still_px``, ``arrive_area``): :class:`vision.arrival.ArrivalSettings`.
    """

    capture_s: float
    offset_m: float = 0.0
    pieces: int | None = 39
    path_tolerance_m: float = 5e-5
    tilt_deg: float = 0.0
    height_m: float = 0.0
    approach_m: float = 0.05
    b_mode: str = "tangent"
    b_azimuth_deg: float = 0.0
    start_near_m: tuple[float, float] | None = None
    turn_m: float | None = None
    arrival: ArrivalSettings = ArrivalSettings()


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
    fps: float | None = None  # asked of a real camera (and a recording's clock)
    exposure: float | None = None  # asked of a real camera, in its driver's units
    R_cell_cam: tuple[tuple[float, ...], ...] | None = None  # calibrated pose, if any
    p_cell_cam_m: tuple[float, float, float] | None = None

    def nominal(self) -> CameraModel:
        """The scene's look-at: the ideal pinhole of the field of view (the twin's
        camera as the scene places it)."""
        return CameraModel.look_at(
            self.position_m, self.target_m, self.up, self.fov_deg, (self.width_px, self.height_px)
        )

    def model(self) -> CameraModel:
        """The camera model: calibrated intrinsics when the scene names a calibration
        file (a real camera), else the ideal pinhole of the field of view (the twin's);
        the calibrated pose when the file has one (``calibrate --extrinsic``), else the
        look-at."""
        ideal = self.nominal()
        K = ideal.K if self.K is None else np.asarray(self.K, dtype=float)
        dist = ideal.dist if self.dist is None else np.asarray(self.dist, dtype=float)
        R, p = ideal.R_cell_cam, ideal.p_cell_cam_m
        if self.R_cell_cam is not None:
            R = np.asarray(self.R_cell_cam, dtype=float)
            p = np.asarray(self.p_cell_cam_m, dtype=float)
        return CameraModel(K, dist, ideal.size_px, R, p)

    def view_m(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """Eye, target and up for the twin's renderer: the calibrated pose where there is
        one (so the twin sees what the real camera sees), else the scene's look-at."""
        if self.R_cell_cam is None:
            return self.position_m, self.target_m, self.up
        R = np.asarray(self.R_cell_cam, dtype=float)
        p = np.asarray(self.p_cell_cam_m, dtype=float)
        return tuple(p), tuple(p + R[:, 2]), tuple(-R[:, 1])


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
        accel_time_s: The commands sent (to the robot and to the twin alike) reach a
            joint's full speed from rest in no less than this [s]: the acceleration limit
            of the reference shaping and of every stop.
        stop_controller_misses: Communications the controller reports it could not make
            (the rises of its TCount) after which the motion stops; each one warns.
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
    belt_home_q7_m: float | None = None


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
        belt_home_q7_m=(t.number("belt_home_q7_mm") / 1000.0 if t.has("belt_home_q7_mm") else None),
    )
    if (
        out.stop_rad <= out.warn_rad
        or out.stop_tcp_m <= out.warn_tcp_m
        or out.stop_q7_m <= out.warn_q7_m
    ):
        raise t.error("", "expected the stop thresholds above the warning ones")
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
        part_file = (folder / pt.string("file")).resolve()
        if not part_file.is_file():
            raise pt.error("file", f"no part file at {part_file}")
        arrive = pt.number("arrive_s", 0.0)
        if arrive < 0 or (parts and arrive <= parts[-1].arrive_s):
            raise pt.error("arrive_s", "expected arrival times from 0 on, each after the last")
        tool = []
        for key in ("tilt_deg", "b_azimuth_deg"):
            if pt.has(key):
                tool.append((key, pt.number(key)))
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
                load_part(part_file),
                position,
                math.radians(pt.number("yaw_deg", 0.0)),
                arrive,
                tuple(tool),
            )
        )
        pt.done()
    return tuple(parts)


def load_camera(top: Table, folder: Path) -> CameraSettings | None:
    cam = top.table("camera", required=False)
    if cam is None:
        return None
    size = cam.numbers("size_px", 2)
    if any(v < 16 or v != int(v) for v in size):
        raise cam.error("size_px", f"expected two whole numbers of at least 16, got {size}")
    fov = cam.number("fov_deg", positive=True)
    if fov >= 170:
        raise cam.error("fov_deg", "expected a field of view below 170 deg")
    K = dist = pose = None
    if cam.raw("calibration", None) is not None:
        K, dist, pose = _load_calibration(cam, folder, (int(size[0]), int(size[1])))
    camera = CameraSettings(
        tuple(cam.numbers("position_m", 3)),
        tuple(cam.numbers("target_m", 3)),
        tuple(cam.numbers("up", 3, [0.0, 1.0, 0.0])),
        fov,
        int(size[0]),
        int(size[1]),
        K,
        dist,
        fps=cam.number("fps", positive=True) if cam.has("fps") else None,
        exposure=cam.number("exposure") if cam.has("exposure") else None,
        R_cell_cam=None if pose is None else pose[0],
        p_cell_cam_m=None if pose is None else pose[1],
    )
    cam.done()
    return camera


def load_vision(
    top: Table, parts: tuple[PlacedPart, ...], camera: CameraSettings | None
) -> VisionSettings | None:
    vt = top.table("vision", required=False)
    if vt is None:
        return None
    if not parts or camera is None:
        raise vt.error("", "a camera-made path needs the scene's [part] and [camera]")
    # The paper's 39 even pieces unless a tolerance is asked for (the fewest knots within
    # it: near-sharp corners, which the arm may not turn at the tool's speed)
    if vt.has("pieces") and vt.has("path_tolerance_mm"):
        raise vt.error("pieces", "give pieces or path_tolerance_mm, not both")
    pieces = None
    if not vt.has("path_tolerance_mm"):
        pieces = vt.number("pieces", 39)
        if pieces < 4 or pieces != int(pieces):
            raise vt.error("pieces", f"expected a whole number of at least 4, got {pieces}")
        pieces = int(pieces)
    vision = VisionSettings(
        capture_s=vt.number("capture_s", 0.0),
        offset_m=vt.number("offset_mm", 0.0) / 1000.0,
        pieces=pieces,
        path_tolerance_m=vt.number("path_tolerance_mm", 0.05, positive=True) / 1000.0,
        tilt_deg=vt.number("tilt_deg", 0.0),
        height_m=vt.number("height_mm", 0.0) / 1000.0,
        approach_m=vt.number("approach_mm", 50.0) / 1000.0,
        b_mode=vt.string("b_mode", "tangent"),
        b_azimuth_deg=vt.number("b_azimuth_deg", 0.0),
        start_near_m=(
            tuple(v / 1000.0 for v in vt.numbers("start_near_mm", 2))
            if vt.has("start_near_mm")
            else None
        ),
        turn_m=vt.number("turn_mm", 0.0) / 1000.0 if vt.has("turn_mm") else None,
        arrival=_arrival(vt),
    )
    if vision.turn_m is not None and vision.turn_m < 0:
        raise vt.error("turn_mm", f"expected 0 or more, got {vision.turn_m * 1000.0:g}")
    if vision.b_mode not in B_MODES:
        raise vt.error("b_mode", f"expected one of {', '.join(B_MODES)}, got {vision.b_mode!r}")
    vt.done()
    return vision


def _arrival(vt: Table) -> ArrivalSettings:
    frames = vt.number("arrive_frames", ArrivalSettings.still_frames)
    if frames < 2 or frames != int(frames):
        raise vt.error("arrive_frames", f"expected a whole number of at least 2, got {frames}")
    return ArrivalSettings(
        still_frames=int(frames),
        still_px=vt.number("arrive_still_px", ArrivalSettings.still_px, positive=True),
        still_area=vt.number("arrive_area", ArrivalSettings.still_area, positive=True),
    )


def _matrix3(t: Table, key: str, what: str) -> tuple[tuple[float, ...], ...]:
    m = t.raw(key, None)
    if not (
        isinstance(m, list)
        and len(m) == 3
        and all(
            isinstance(r, list)
            and len(r) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in r)
            for r in m
        )
    ):
        raise t.error(key, f"expected a 3 x 3 matrix {what}")
    return tuple(tuple(float(v) for v in row) for row in m)


def _load_extrinsic(t: Table) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]] | None:
    """The camera's pose from a calibration file's ``[extrinsic]`` (None: it has none)."""
    e = t.table("extrinsic", required=False)
    if e is None:
        return None
    R = _matrix3(e, "R_cell_cam", "(the camera's axes as columns)")
    if not np.allclose(np.asarray(R) @ np.asarray(R).T, np.eye(3), atol=1e-6):
        raise e.error("R_cell_cam", "expected a rotation matrix (orthonormal)")
    p = tuple(e.numbers("p_cell_cam_m", 3))
    _matrix3(e, "board_R_cell", "(the board's axes as columns)")
    e.numbers("board_origin_m", 3)
    e.number("reprojection_px", 0.0)
    e.done()
    return R, p


def _load_calibration(
    cam: Table, folder: Path, size: tuple[int, int]
) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...], tuple | None]:
    """K, distortion and the pose (None: the look-at) from the calibration file the
    scene's camera names."""
    file = (folder / cam.string("calibration")).resolve()
    if not file.is_file():
        raise cam.error("calibration", f"no calibration file at {file}")
    t = Table(file, read_toml(file))
    K = _matrix3(t, "K", "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
    dist = t.numbers("dist", 5)
    calib_size = tuple(int(v) for v in t.numbers("size_px", 2))
    t.number("rms_px", 0.0)
    t.number("images", 0.0)
    pose = _load_extrinsic(t)
    t.done()
    if calib_size != size:
        raise cam.error(
            "calibration",
            f"{file.name} is for {calib_size[0]} x {calib_size[1]} px images, the camera "
            f"gives {size[0]} x {size[1]} px; calibrate in this camera mode",
        )
    return K, tuple(dist), pose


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
