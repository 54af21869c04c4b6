"""What a run is asked to do besides its scene: :class:`RunOptions`, the typed form of
``twincell run``'s flags, checked when made (the checks that need the scene:
:meth:`RunOptions.check`). An error names the flag a user of the command line types, and
the field it sets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from control.errors import TwincellError
from hardware.realtime import DEFAULT_PRIORITY
from twin.files.scene import Scene, load_scene
from twin.recording.recorder import DEFAULT_HZ, every_periods

__all__ = ["Q7_CASES", "RunOptions", "load_run_scene", "without_mismatch"]

Q7_CASES = {"relay": ("system",), "planned": ("planned",), "both": ("system", "planned")}
"""The cases that move q7, by ``q7`` (``--q7``; the scene's ``q7_mode`` where None)."""


@dataclass(frozen=True)
class RunOptions:
    """How a scene is run (the defaults are ``twincell run SCENE``'s).

    ``kinematic``: no twin, the joints their references; ``exact_model``: the twin's bodies
    without ``[twin.mismatch]``; ``gui``: PyBullet's window. ``robot``, ``conveyor``: device
    URIs (``melfa://HOST:PORT``, ``serial:///dev/ttyUSB0``, ``emulator``) driven in lockstep
    with the twin; ``clear_faults``: the board's latched fault cleared at the start.
    ``camera``: ``twin``, ``device:N`` or ``file:VIDEO_OR_PATTERN``; ``parts``: with a real
    camera, the parts to watch for. ``q7``: ``relay``, ``planned`` or ``both`` (None: the
    scene's); ``held``: with devices, the held case too, in the twin alone. ``jobs``:
    processes for the twin's cases (None: up to 2). ``realtime``, ``rt_priority``: the
    lockstep loop under SCHED_FIFO at this priority where the OS permits. ``mcap``,
    ``mcap_hz`` [Hz]: each case recorded as MCAP at this rate of periods; ``live``,
    ``live_host``, ``live_port``: the lead case served to Foxglove. ``parts_db``: the parts
    log (None: beside the run folder). ``report``: the figures and report.html drawn at
    the end (a study's trials leave them out)."""

    kinematic: bool = False
    exact_model: bool = False
    gui: bool = False
    robot: str | None = None
    conveyor: str | None = None
    clear_faults: bool = False
    camera: str = "twin"
    parts: int | None = None
    q7: str | None = None
    held: bool = False
    jobs: int | None = None
    realtime: bool = True
    rt_priority: int = DEFAULT_PRIORITY
    mcap: bool = True
    mcap_hz: float = DEFAULT_HZ
    live: bool = False
    live_host: str = "127.0.0.1"
    live_port: int = 8765
    parts_db: str | Path | None = None
    report: bool = True

    def __post_init__(self) -> None:
        if self.parts is not None and self.parts < 1:
            raise TwincellError(f"--parts (parts): expected at least 1, got {self.parts}")
        if self.camera == "twin":
            if self.parts is not None:
                raise TwincellError("--parts goes with a real --camera (device:N or file:...)")
        else:
            kind, _, rest = self.camera.partition(":")
            if kind not in ("device", "file") or not rest:
                raise TwincellError(
                    f"--camera {self.camera!r}: expected twin, device:N, device:/dev/videoN "
                    "or file:VIDEO_OR_PATTERN"
                )
        if self.q7 is not None and self.q7 not in Q7_CASES:
            raise TwincellError(
                f"--q7 (q7): expected one of {', '.join(Q7_CASES)}, got {self.q7!r}"
            )
        if self.jobs is not None and self.jobs < 1:
            raise TwincellError(f"--jobs (jobs): expected at least 1, got {self.jobs}")
        if self.hardware and self.kinematic:
            raise TwincellError("--robot and --conveyor need the twin: drop --kinematic")
        if self.mcap and not self.mcap_hz > 0:
            raise TwincellError(f"--mcap-hz: expected a positive rate, got {self.mcap_hz:g}")
        if self.live and not self.mcap:
            raise TwincellError("--live serves what the recording makes: drop --no-mcap")
        if not 0 <= self.live_port <= 65535:
            raise TwincellError(f"--live-port: expected 0..65535, got {self.live_port}")

    @property
    def hardware(self) -> bool:
        """Whether a device is driven in lockstep with the twin."""
        return bool(self.robot or self.conveyor)

    @property
    def dynamic(self) -> bool:
        """Whether the twin runs (not ``kinematic``)."""
        return not self.kinematic

    @property
    def camera_source(self) -> str | None:
        """The real camera's source, or None for the twin's."""
        return None if self.camera == "twin" else self.camera

    def moving_cases(self, scene_q7_mode: str) -> tuple[str, ...]:
        """The cases that move q7, the first the lead (the live view's, the lockstep's)."""
        return Q7_CASES[self.q7 or scene_q7_mode]

    def check(self, scene: Scene) -> None:
        """The checks that need the scene, made before
        anything is written."""
        if self.dynamic and scene.twin is None:
            raise TwincellError(
                f"{scene.path}: a dynamic run needs the scene's [drives] table; add it, "
                "or run with --kinematic"
            )
        source = self.camera_source
        if source is not None:
            kind, _, rest = source.partition(":")
            if kind == "file" and "%" not in rest and not Path(rest).is_file():
                raise TwincellError(f"--camera {source!r}: no such file")
            if scene.vision is None or scene.camera is None:
                raise TwincellError(
                    f"{scene.path}: --camera needs the scene's [camera] and [vision]"
                )
        if self.mcap:
            every_periods(scene.control.dt_s, self.mcap_hz)


def without_mismatch(scene: Scene) -> Scene:
    """``scene`` with its twin without ``[twin.mismatch]`` (the bodies exactly what the
    controllers are told)."""
    if scene.twin is None or scene.twin.mismatch is None:
        return scene
    return dataclasses.replace(scene, twin=dataclasses.replace(scene.twin, mismatch=None))


def load_run_scene(path: str | Path, exact_model: bool = False) -> Scene:
    """The scene of a run; ``exact_model``: :func:`without_mismatch`."""
    scene = load_scene(Path(path))
    return without_mismatch(scene) if exact_model else scene
