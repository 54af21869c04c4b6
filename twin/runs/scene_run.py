"""``twincell run`` as a function: a scene's cases on the twin (side by side in two
processes where there are two cores), or in lockstep with the robot and the conveyor, into
a run folder, then its figures and its report (:func:`run_scene`, public as
:func:`twin.run_scene`). It prints nothing: its lines go to the ``twincell.run`` logger
(info; warnings as warnings), each case's share of its path to a callback."""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

from control.errors import TwincellError
from twin.case.loop import initial_config
from twin.files.scene import Scene
from twin.partslog import parts_db_path
from twin.recording.recorder import every_periods
from twin.runfolder.layout import new_run_folder, write_json
from twin.runs.lines import case_lines
from twin.runs.one_by_one import open_devices, run_one_by_one
from twin.runs.options import RunOptions, load_run_scene, without_mismatch
from twin.runs.side_by_side import run_side_by_side
from twin.runs.sinks import CaseSinks, Recording, case_summary
from twin.signals import FLAG, SignalStopError, signals_as_flag

__all__ = ["load_run_scene", "run_scene"]

log = logging.getLogger("twincell.run")


def run_scene(
    scene: str | Path | Scene,
    folder: str | Path | None = None,
    options: RunOptions | None = None,
    on_progress: Callable[[str, float], None] | None = None,
) -> dict:
    """Runs ``scene`` (a scene file, or one loaded) as ``options`` say (None: as
    ``twincell run SCENE``) into ``folder`` (None: a new one under runs/), and returns its
    summary, as summary.json has it. ``on_progress(case, fraction)``: each case's share of
    its path as it runs. A run that ends early (a signal: :class:`SignalStopError`; a case
    that failed: :class:`TwincellError`) raises after its record is written."""
    _not_in_a_child_s_start()
    options = options or RunOptions()
    if not isinstance(scene, Scene):
        scene = load_run_scene(scene)
    if options.exact_model:  # (of the scene as given, not its file read again)
        scene = without_mismatch(scene)
    options.check(scene)
    # the devices are opened before anything is written: an address that does not
    # parse, resolve or open leaves no run folder behind
    devices = open_devices(scene, options) if options.hardware else None
    # SIGTERM, SIGINT and SIGHUP from here on only set the flag (twin.signals): the case
    # loop ends on it at a period's start, through the decelerating stop, its record kept
    with signals_as_flag():
        try:
            return _Run(scene, folder, options, on_progress).run(devices)
        finally:
            if devices is not None:
                devices.close()


def _not_in_a_child_s_start() -> None:
    """Refuses a run asked for while a child process of a run starts: a process the run
    spawns (its recording, the planner) imports the main script again, and a script
    that calls :func:`run_scene` unguarded would start the whole run once more in it."""
    import multiprocessing.process

    if getattr(multiprocessing.process.current_process(), "_inheriting", False):
        raise TwincellError(
            "twin.run_scene was called while a process the run started was importing "
            'the main script: put the script\'s call under if __name__ == "__main__":'
        )


class _Run:
    """One run's folder and summary, as its cases fill them."""

    def __init__(self, scene: Scene, folder, options: RunOptions, on_progress) -> None:
        self.scene, self.options, self.on_progress = scene, options, on_progress
        self.folder = Path(folder) if folder is not None else new_run_folder(scene.name)
        self.config = initial_config(scene)
        self.summary = _summary_head(scene, self.config, options.dynamic)
        self.parts_db = parts_db_path(self.folder, options.parts_db)
        self.movers = options.moving_cases(scene.control.q7_mode)
        self.every = every_periods(scene.control.dt_s, options.mcap_hz) if options.mcap else None

    def run(self, devices) -> dict:
        """The cases, then the figures; the summary."""
        o, folder, summary = self.options, self.folder, self.summary
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "events.jsonl").write_text("", encoding="utf-8")
        if o.hardware:
            summary["robot"], summary["conveyor"] = o.robot, o.conveyor
        summary["camera"] = o.camera_source or "twin"
        log.info(f"scene {self.scene.name}: K = {self.config}, run folder {folder}")
        cases, movers = self._cases()
        summary["lead_case"] = movers[0]
        summary["run_cases"] = list(cases)
        write_json(folder / "summary.json", summary)
        jobs = o.jobs if o.jobs is not None else min(2, os.cpu_count() or 1)
        if o.dynamic and not o.hardware and not o.gui and len(cases) > 1 and jobs > 1:
            self._side_by_side(cases)
        else:
            self._one_by_one(cases, devices)
        rtf = summary.get("real_time_factor")
        if o.dynamic and rtf is not None:
            log.info(f"  real-time factor {rtf:.2f} (simulated s per wall s)")
        self._finish()
        return summary

    def _cases(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The cases to run and those that move q7. The movers: the relay's system, the
        planned, or both; the first leads. On hardware it runs in lockstep with the twin,
        first (the devices are open from the start; the held case drives the arm into its
        limits by design), the other mover and, with ``held``, the held case after it in
        the twin alone. A live camera is watched by one case only: the lead's."""
        o, movers = self.options, self.movers
        cases = ("held", *movers) if not o.hardware else (*movers, *(("held",) if o.held else ()))
        source = o.camera_source
        if source is not None and source.startswith("device:"):
            if o.parts is None:
                log.info("  a live camera: the run ends after --parts parts, or at Ctrl-C")
            if len(cases) > 1:
                log.info(
                    f"  a live camera: the {movers[0]} case only (another would need its own parts)"
                )
                cases = movers[:1]
        return cases, movers

    def _sinks(self, case: str, wall_clock: bool) -> CaseSinks:
        """Where ``case`` writes (its recording as the options say)."""
        o, recording = self.options, None
        if self.every is not None:
            lead = case == self.movers[0]
            live = (o.live_host, o.live_port) if o.live and lead else None
            recording = Recording(case, self.every, live, wall_clock)
        return CaseSinks(self.folder, recording, self.parts_db)

    def _side_by_side(self, cases: tuple[str, ...]) -> None:
        """The twin's cases each in its own process; a case that failed fails the run,
        after every case's record is written."""
        t0 = time.perf_counter()
        done = run_side_by_side(
            self.scene,
            cases,
            self.config,
            {case: self._sinks(case, wall_clock=False) for case in cases},
            self.options.camera_source,
            self.options.parts,
            self.on_progress,
        )
        wall = time.perf_counter() - t0
        simulated, failed = 0.0, None
        for case in cases:
            simulated += done[case]["duration_s"]
            self.summary["real_time_factor"] = round(simulated / wall, 3)
            self._record(case, done[case])
            end = done[case]["end"]
            if failed is None and end["how"] not in ("completed", "stopped"):
                failed = (case, end)
        if failed is not None:
            case, end = failed
            self._finish(ended=end["how"])
            if FLAG.raised:  # (the cases ended on it: the run says so, not as an error)
                raise SignalStopError(FLAG.why, FLAG.how)
            raise TwincellError(f"the {case} case ended by {end['reason']}")

    def _one_by_one(self, cases: tuple[str, ...], devices) -> None:
        """The cases one after the other; a case that failed has its record written, and
        its error goes on up."""
        simulated = wall = 0.0
        for case, result, recorded, lockstep, error, seconds in run_one_by_one(
            self.scene,
            cases,
            self.config,
            {c: self._sinks(c, wall_clock=devices is not None and c == cases[0]) for c in cases},
            self.options,
            devices,
            self.on_progress,
        ):
            if error is not None:
                if result is not None:
                    self._record(case, case_summary(result, recorded), lockstep)
                    self._finish(ended=result.end_how)
                raise error
            wall += seconds
            simulated += result.duration_s
            if result.dynamic:
                self.summary["real_time_factor"] = round(simulated / wall, 3)
            self._record(case, case_summary(result, recorded), lockstep)

    def _record(self, case: str, entry: dict, lockstep=None) -> None:
        """A finished case into summary.json (rewritten), and its lines said
        (``lockstep``: its plant, whose figures go in)."""
        if lockstep is not None:
            entry["lockstep"] = lockstep.report()
            self.summary["realtime"] = entry["lockstep"]["realtime"]
        self.summary["cases"][case] = entry
        write_json(self.folder / "summary.json", self.summary)
        for line in case_lines(case, entry):
            log.info(line)

    def _finish(self, ended: str = "completed") -> None:
        """The figures, the summary and the report (with ``options.report``). ``ended``:
        how the run ended (a case that failed: ``error``, ``interrupted``,
        ``terminated``; the report is still made, of what was logged, and ``finished``
        stays false)."""
        folder, summary = self.folder, self.summary
        summary["ended"] = ended
        write_json(folder / "summary.json", summary)
        if not self.options.report:
            summary["figures"] = []
            summary["finished"] = ended == "completed"
            write_json(folder / "summary.json", summary)
            log.info(f"summary: {folder / 'summary.json'}")
            return
        from twin.report.figures import plot_run
        from twin.report.page import inspect_run

        try:
            figures = plot_run(folder, self.scene.control.thresholds.as_tuple())
            summary["figures"] = [p.name for p in figures]
            summary["finished"] = ended == "completed"
            write_json(folder / "summary.json", summary)
            log.info(f"summary: {folder / 'summary.json'}")
            log.info(f"report: {inspect_run(folder)}")
        except Exception as e:
            if ended == "completed":
                raise
            # a failed run's record is on disk already; its figures are a courtesy
            log.warning(f"  (no report of the failed run: {type(e).__name__}: {e})")


def _summary_head(scene: Scene, config: tuple[int, int, int], dynamic: bool) -> dict:
    """summary.json before any case has run."""
    c = scene.control
    summary: dict = {
        "format": "twincell-run/1",
        "scene": str(scene.path),
        "scene_name": scene.name,
        "mode": "dynamic" if dynamic else "kinematic",
        "config": list(config),
        "dt_s": c.dt_s,
        "tool_speed_m_s": c.tool_speed_m_s,
        "thresholds": list(c.thresholds.as_tuple()),
        "v7_m_s": c.v7_m_s,
        "dq7_m": c.dq7_m,
        "deadband": c.deadband,
        "speed_ramp_s": c.speed_ramp_s,
        "path_accel_m_s2": c.path_accel_m_s2,
        "finished": False,
        # the report's verdict: each part's D_part (or D) against this
        "inspection": {"tolerance_mm": round(scene.tolerance_m * 1000.0, 6)},
        "cases": {},
    }
    if dynamic:
        from twin.sim.drives import CONTROLLER_NAMES, Q7_PI_NAME

        d = scene.twin.drives
        name = CONTROLLER_NAMES[d.controller]
        mm = scene.twin.mismatch
        summary["twin"] = {
            "controller": name + (f"; {Q7_PI_NAME}, {d.q7_pi}" if d.q7_pi else ""),
            "controller_key": d.controller,
            "observer_rad_s": d.observer_rad_s if d.controller == "pid_dob" else None,
            "J_nom_kg_m2": list(d.J_nom_kg_m2),
            # the bodies against what the controllers are told: the draw, or exact
            "mismatch": None if mm is None else {"seed": mm.seed, **mm.draw().as_dict()},
            "physics_dt_s": scene.twin.physics_dt_s,
            "supply_V": d.supply_V,
            "gear_ratio": d.gear_ratio,
            "axis_radius_m": d.axis_radius_m,
            "reflected_inertia": list(d.reflected_inertia),
            "viscous": list(d.viscous),
            "coulomb": list(d.coulomb),
            "omega_rad_s": list(d.omega_rad_s),
            "zeta": d.zeta,
            "ki_per_s3": d.ki_per_s3,
            "axis_mass_kg": scene.twin.axis_mass_kg,
        }
    return summary
