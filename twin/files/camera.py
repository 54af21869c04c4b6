"""The camera's tables of a scene file: the cell's camera (``[camera]``, with an optional
calibration file) and the camera in the loop (``[vision]``), read into frozen
dataclasses."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.files.tables import PlacedPart
from twin.files.toml import Table, read_toml
from vision.arrival import ArrivalSettings
from vision.camera import CameraModel
from vision.toolpath import B_MODES, TILT_MODES, ToolPathSettings

__all__ = ["PATH_SOURCES", "CameraSettings", "VisionSettings", "load_camera", "load_vision"]

PATH_SOURCES = ("image", "drawing")
"""Where a part's tool path may come from (``[vision] path_from``)."""


@dataclass(frozen=True)
class VisionSettings:
    """The camera in the loop (``[vision]``): when the picture is taken and how the tool
    follows the part's contour.

    Attributes:
        capture_s: When the image is taken, after the part's arrival [s]; the path it
            gives arrives then.
        offset_m, pieces, path_tolerance_m, tilt_deg, tilt_mode, tilt_azimuth_deg,
            height_m, approach_m, b_mode, b_azimuth_deg, start_near_m, turn_m: See
            :class:`vision.toolpath.ToolPathSettings`
            (``pieces`` None: as few as keep the path within the tolerance).
        arrival: When a part a real camera sees counts as arrived (``arrive_frames``,
            ``arrive_still_px``, ``arrive_area``): :class:`vision.arrival.ArrivalSettings`.
        path_from: Where the tool path comes from: ``image``, the contour the camera saw;
            ``drawing``, the part's drawing placed where the camera saw it (its exact
            curves, no edge noise; every part needs a drawing).
    """

    capture_s: float
    offset_m: float = 0.0
    pieces: int | None = 39
    path_tolerance_m: float = 5e-5
    tilt_deg: float = 0.0
    tilt_mode: str = "across"
    tilt_azimuth_deg: float = 0.0
    height_m: float = 0.0
    approach_m: float = 0.05
    b_mode: str = "tangent"
    b_azimuth_deg: float = 0.0
    start_near_m: tuple[float, float] | None = None
    turn_m: float | None = None
    arrival: ArrivalSettings = ArrivalSettings()
    path_from: str = "image"

    def tool_path(self, tool: tuple[tuple[str, object], ...] = ()) -> ToolPathSettings:
        """How the tool follows a part's contour: these settings, with a part's own
        program (``tool``: :attr:`twin.files.tables.PlacedPart.tool`) over them."""
        return dataclasses.replace(
            ToolPathSettings(
                offset_m=self.offset_m,
                pieces=self.pieces,
                path_tolerance_m=self.path_tolerance_m,
                tilt_deg=self.tilt_deg,
                tilt_mode=self.tilt_mode,
                tilt_azimuth_deg=self.tilt_azimuth_deg,
                height_m=self.height_m,
                approach_m=self.approach_m,
                b_mode=self.b_mode,
                b_azimuth_deg=self.b_azimuth_deg,
                start_near_m=self.start_near_m,
                turn_m=self.turn_m,
            ),
            **dict(tool),
        )


@dataclass(frozen=True)
class CameraSettings:
    """The cell's camera (``[camera]``), a pinhole looking from ``position_m`` at
    ``target_m`` (base frame at q7 = 0), with its vertical field of view and image size;
    ``samples_per_px``: the twin's picture rendered at n times the size and each pixel
    the mean of its n x n (a sensor's pixel gathers the light over its area: an edge
    across it shows as a grey between the two sides, not as a step at its centre);
    ``area_edges``: each pixel a part's edge crosses given the exact share of its area
    the part covers, from the part's geometry (:mod:`twin.sim.imaging`), whatever the
    samples; ``blur_px``: the lens's point spread on the twin's picture (a Gaussian's
    sigma [px], 0 for none); ``noise_grey``: the sensor's noise on it (a Gaussian's sigma
    in grey levels, 0 for none), drawn from ``noise_seed`` and the picture's number, so a
    run's pictures are the same each time it runs; ``light_gradient`` (gx, gy): the
    light's change across the view, left to right and top to bottom, a share of it;
    ``vignetting``: the share the lens dims the corners by; ``gain``: the sensor's (a
    picture too bright saturates); ``belt_texture_grey``: the belt's texture (its sigma,
    grey levels; fixed to the belt, riding with it) of grain ``belt_texture_mm``;
    ``part_highlight``: a ring light's highlight on the part, the share it brightens it
    by where it mirrors, over ``part_highlight_mm`` (a Gaussian's radius on its top). A
    calibrated camera's distortion is applied to the twin's picture (it images as the
    real camera). ``ideal``: the picture as PyBullet draws it, none of these
    (:mod:`twin.sim.optics`).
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
    samples_per_px: int = 1  # the twin's: each pixel the mean of n x n rendered ones
    area_edges: bool = False  # the twin's: a part's edge pixels its exact area share
    blur_px: float = 0.0  # the twin's: the lens's point spread, a Gaussian's sigma [px]
    noise_grey: float = 0.0  # the twin's: the sensor's noise, a sigma [grey levels of 255]
    noise_seed: int = 0  # the twin's: its generator's seed (each picture its own draw)
    light_gradient: tuple[float, float] = (0.0, 0.0)  # the twin's: across x, y [share]
    vignetting: float = 0.0  # the twin's: the corners dimmed by this share
    gain: float = 1.0  # the twin's: the sensor's gain
    belt_texture_grey: float = 0.0  # the twin's: the belt's texture, a sigma [grey levels]
    belt_texture_mm: float = 2.0  # the twin's: its grain [mm]
    part_highlight: float = 0.0  # the twin's: a ring light's highlight on the part [share]
    part_highlight_mm: float = 40.0  # the twin's: its radius on the part's top [mm]
    ideal: bool = False  # the twin's: PyBullet's picture as it is

    def nominal(self) -> CameraModel:
        """The scene's look-at: the ideal pinhole of the field of view (the twin's
        camera as the scene places it)."""
        return CameraModel.look_at(
            self.position_m,
            self.target_m,
            self.up,
            self.fov_deg,
            (self.width_px, self.height_px),
            self.samples_per_px,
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
        samples_per_px=int(cam.number("samples_per_px", 1, positive=True)),
        area_edges=cam.boolean("area_edges", False),
        blur_px=cam.number("blur_px", 0.0),
        noise_grey=cam.number("noise_grey", 0.0),
        noise_seed=int(cam.number("noise_seed", 0)),
        light_gradient=tuple(cam.numbers("light_gradient", 2, [0.0, 0.0])),
        vignetting=cam.number("vignetting", 0.0),
        gain=cam.number("gain", 1.0, positive=True),
        belt_texture_grey=cam.number("belt_texture_grey", 0.0),
        belt_texture_mm=cam.number("belt_texture_mm", 2.0, positive=True),
        part_highlight=cam.number("part_highlight", 0.0),
        part_highlight_mm=cam.number("part_highlight_mm", 40.0, positive=True),
        ideal=cam.boolean("ideal", False),
    )
    _check_image_model(cam, camera)
    if not 0.0 <= camera.noise_grey <= 50.0:
        raise cam.error("noise_grey", f"expected 0 to 50 grey levels, got {camera.noise_grey}")
    if cam.has("noise_seed") and (
        cam.number("noise_seed") != camera.noise_seed or camera.noise_seed < 0
    ):
        raise cam.error("noise_seed", "expected a whole number, 0 or more")
    if not 0.0 <= camera.blur_px <= 5.0:
        raise cam.error("blur_px", f"expected 0 to 5 px, got {camera.blur_px}")
    if cam.has("samples_per_px") and not 1 <= cam.number("samples_per_px") <= 8:
        raise cam.error("samples_per_px", "expected a whole number, 1 to 8")
    if cam.has("samples_per_px") and cam.number("samples_per_px") != camera.samples_per_px:
        raise cam.error("samples_per_px", "expected a whole number, 1 to 8")
    cam.done()
    return camera


_IMAGE_KEYS = {  # (each one's value that does nothing)
    "area_edges": False,
    "blur_px": 0.0,
    "noise_grey": 0.0,
    "light_gradient": (0.0, 0.0),
    "vignetting": 0.0,
    "gain": 1.0,
    "belt_texture_grey": 0.0,
    "part_highlight": 0.0,
}


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _check_image_model(cam: Table, camera: CameraSettings) -> None:
    """The twin camera's image settings each in its range; none beside ``ideal``."""
    if camera.ideal:
        given = [k for k, none in _IMAGE_KEYS.items() if getattr(camera, k) != none]
        if given:
            raise cam.error(
                given[0],
                "ideal = true is PyBullet's picture as it is: set this key to "
                f"{_toml_value(_IMAGE_KEYS[given[0]])} or drop ideal",
            )
    if not all(-0.9 <= g <= 0.9 for g in camera.light_gradient):
        raise cam.error("light_gradient", f"expected each -0.9 to 0.9, got {camera.light_gradient}")
    if not 0.0 <= camera.vignetting <= 0.9:
        raise cam.error("vignetting", f"expected 0 to 0.9, got {camera.vignetting}")
    if not 0.1 <= camera.gain <= 10.0:
        raise cam.error("gain", f"expected 0.1 to 10, got {camera.gain}")
    if not 0.0 <= camera.belt_texture_grey <= 50.0:
        raise cam.error(
            "belt_texture_grey", f"expected 0 to 50 grey levels, got {camera.belt_texture_grey}"
        )
    if not 0.0 <= camera.part_highlight <= 2.0:
        raise cam.error("part_highlight", f"expected 0 to 2, got {camera.part_highlight}")
    if not 0.1 <= camera.belt_texture_mm <= 100.0:
        raise cam.error("belt_texture_mm", f"expected 0.1 to 100 mm, got {camera.belt_texture_mm}")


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
        tilt_mode=vt.choice("tilt_mode", TILT_MODES, "across"),
        tilt_azimuth_deg=vt.number("tilt_azimuth_deg", 0.0),
        height_m=vt.number("height_mm", 0.0) / 1000.0,
        approach_m=vt.number("approach_mm", 50.0) / 1000.0,
        b_mode=vt.choice("b_mode", B_MODES, "tangent"),
        b_azimuth_deg=vt.number("b_azimuth_deg", 0.0),
        start_near_m=(
            tuple(v / 1000.0 for v in vt.numbers("start_near_mm", 2))
            if vt.has("start_near_mm")
            else None
        ),
        turn_m=vt.number("turn_mm", 0.0) / 1000.0 if vt.has("turn_mm") else None,
        arrival=_arrival(vt),
        path_from=vt.choice("path_from", PATH_SOURCES, "image"),
    )
    if vision.path_from == "drawing":
        for i, p in enumerate(parts):
            if p.check is None:
                raise vt.error(
                    "path_from",
                    f"a path from the drawing: part[{i}] ({p.part.name}) has no drawing",
                )
    if vision.turn_m is not None and vision.turn_m < 0:
        raise vt.error("turn_mm", f"expected 0 or more, got {vision.turn_m * 1000.0:g}")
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
