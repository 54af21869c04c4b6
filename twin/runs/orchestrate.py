"""``twincell run``: a scene's cases on the twin (side by side in two processes where
there are two cores), or in lockstep with the robot and the conveyor, into a run folder;
then its figures and its report."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import signal
import sys
import time
from pathlib import Path

from control.errors import TwincellError
from twin.files.scene import Scene, load_scene
from twin.partslog import open_parts_log, parts_db_path
from twin.runs.case import case_result_of, initial_config, run_case
from twin.runs.folder import CaseLog, new_run_folder, write_json
from twin.runs.progress import progress_bar
from twin.signals import FLAG, SIGNALS, SignalStopError, signals_as_flag

__all__ = ["load_run_scene", "run_scene", "run_twin_case"]


def run_scene(args: argparse.Namespace) -> int:
    """``twincell run``: the held-q7 baseline and the system, into a run folder (the
    arguments as :func:`twin.cli.build_parser` makes them)."""
    scene = load_run_scene(args.scene, getattr(args, "exact_model", False))
    config = initial_config(scene)
    dynamic = not args.kinematic
    if dynamic and scene.twin is None:
        raise TwincellError(
            f"{scene.path}: a dynamic run needs the scene's [drives] table; add it, "
            "or run with --kinematic"
        )
    hardware = bool(args.robot or args.conveyor)
    if hardware and not dynamic:
        raise TwincellError("--robot and --conveyor need the twin: drop --kinematic")
    camera = _camera_source(scene, args)
    _check_recording(scene, args)
    # the devices are opened before anything is written: an address that does not
    # parse, resolve or open leaves no run folder behind
    devices = _lockstep_plant(scene, args) if hardware else None
    # SIGTERM, SIGINT and SIGHUP from here on only set the flag (twin.signals): the case
    # loop ends on it at a period's start, through the decelerating stop, its record kept
    with signals_as_flag():
        try:
            return _run_scene(scene, config, dynamic, hardware, camera, devices, args)
        finally:
            if devices is not None:
                devices.close()


def _run_scene(scene, config, dynamic, hardware, camera, devices, args) -> int:
    """:func:`run_scene` once the scene and the devices are open (``devices``: the
    lockstep plant, or None)."""
    folder = Path(args.output) if args.output else new_run_folder(scene.name)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "events.jsonl").write_text("", encoding="utf-8")
    summary = _summary_head(scene, config, dynamic)
    if hardware:
        summary["robot"] = args.robot
        summary["conveyor"] = args.conveyor
    summary["camera"] = camera or "twin"
    write_json(folder / "summary.json", summary)
    print(f"scene {scene.name}: K = {config}, run folder {folder}")
    # The cases that move q7 (--q7, else the scene's q7_mode): the relay's system, the
    # planned, or both; the first leads. On hardware it runs in lockstep with the twin,
    # first (the devices are open from the start; the held case drives the arm into its
    # limits by design), the other mover and, with --held, the held case after it in the
    # twin alone. A live camera is watched by one case only: the lead's.
    movers = moving_cases(scene, getattr(args, "q7", None))
    cases = ("held", *movers) if not hardware else (*movers, *(("held",) if args.held else ()))
    if camera is not None and camera.startswith("device:") and len(cases) > 1:
        print(f"  a live camera: the {movers[0]} case only (another would need its own parts)")
        cases = movers[:1]
    summary["lead_case"] = movers[0]
    summary["run_cases"] = list(cases)
    write_json(folder / "summary.json", summary)
    jobs = args.jobs if args.jobs is not None else min(2, os.cpu_count() or 1)
    parallel = dynamic and not hardware and not args.gui and len(cases) > 1 and jobs > 1
    if parallel:
        simulated, wall = _run_side_by_side(scene, cases, config, folder, summary, camera, args)
    else:
        simulated, wall = _run_one_by_one(
            scene, cases, config, folder, summary, camera, args, devices
        )
    if dynamic:
        print(f"  real-time factor {simulated / wall:.2f} (simulated s per wall s)")
    _finish(folder, summary, scene)
    return 0


def _camera_source(scene: Scene, args: argparse.Namespace) -> str | None:
    """The camera ``--camera`` names (None: the twin's), checked before anything runs."""
    spec = getattr(args, "camera", None)
    parts = getattr(args, "parts", None)
    if parts is not None and parts < 1:
        raise TwincellError(f"--parts: expected at least 1, got {parts}")
    if spec in (None, "twin"):
        if parts is not None:
            raise TwincellError("--parts goes with a real --camera (device:N or file:...)")
        return None
    kind, _, rest = spec.partition(":")
    if kind not in ("device", "file") or not rest:
        raise TwincellError(
            f"--camera {spec!r}: expected twin, device:N, device:/dev/videoN or "
            "file:VIDEO_OR_PATTERN"
        )
    if kind == "file" and "%" not in rest and not Path(rest).is_file():
        raise TwincellError(f"--camera {spec!r}: no such file")
    if scene.vision is None or scene.camera is None:
        raise TwincellError(f"{scene.path}: --camera needs the scene's [camera] and [vision]")
    if kind == "device" and parts is None:
        print("  a live camera: the run ends after --parts parts, or at Ctrl-C")
    return spec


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


def _report_case(folder: Path, summary: dict, case: str, case_summary: dict) -> None:
    """A finished case into summary.json (rewritten), and a line on the terminal."""
    summary["cases"][case] = case_summary
    write_json(folder / "summary.json", summary)
    kinds = ", ".join(f"{k} x{len(v)}" for k, v in case_summary["events_by_kind"].items())
    end = (
        f"completed in {case_summary['duration_s']:.2f} s"
        if case_summary["completed"]
        else f"stopped at {case_summary['stopped_at_s']:.3f} s ({case_summary['end']['reason']})"
    )
    deviation = ""
    if case_summary["dynamic"]:
        deviation = (
            f", D max {case_summary['D_max_mm']:.3f} mm rms {case_summary['D_rms_mm']:.3f} mm"
        )
        if case_summary["D_contour_max_mm"] is not None:
            deviation += (
                f" (on the contours: max {case_summary['D_contour_max_mm']:.3f} mm, "
                f"rms {case_summary['D_contour_rms_mm']:.3f} mm)"
            )
    if case_summary.get("D_robot_max_mm") is not None:
        deviation += (
            f"; from the robot's own feedback: D max {case_summary['D_robot_max_mm']:.3f} mm"
        )
        if case_summary["D_robot_contour_max_mm"] is not None:
            deviation += f" (on the contours {case_summary['D_robot_contour_max_mm']:.3f} mm)"
    q7 = case_summary["q7_range_m"]
    q7_text = f", q7 in [{q7[0]:+.3f}, {q7[1]:+.3f}] m" if q7 is not None else ""
    print(f"  {case:<6}: {end}, events: {kinds or 'none'}{q7_text}{deviation}")
    extra = []
    parts = [c for c in case_summary.get("contours", []) if c.get("D_part_max_mm") is not None]
    if parts:  # the answer the report leads with: the tool against the parts' real edges
        each = ", ".join(f"part {c['part']} {c['D_part_max_mm']:.3f}" for c in parts)
        extra.append(f"the tool against the parts' true edges, D_part max [mm]: {each}")
    for c in case_summary.get("captures", []):
        ins = c.get("inspection")
        if ins is None:
            continue
        d = next((x for x in case_summary.get("contours", []) if x["part"] == c["part"]), {})
        d_drawing = d.get("D_drawing_robot_max_mm") or d.get("D_drawing_max_mm")
        extra.append(
            f"part {c['part']} against {ins['drawing']['file']}: {ins['verdict']}, profile "
            f"{ins['profile_max_mm']:+.3f} mm (tolerance {ins['tolerance_mm']:g}), pose "
            f"({ins['pose']['x_mm']:.2f}, {ins['pose']['y_mm']:.2f}) mm "
            f"{ins['pose']['yaw_deg']:.2f} deg"
            + (f", {ins['holes_in_words']}" if ins.get("holes") else "")
            + ("" if d_drawing is None else f", D_drawing max {d_drawing:.3f} mm")
        )
    if case_summary.get("tool_speed_min_m_s") is not None:
        v = case_summary["tool_speed_min_m_s"] * 1000.0
        where = case_summary.get("tool_speed_min_at_m")
        cause = {"joints": "for the arm's joints", "bend": "round the tightest bend"}.get(
            case_summary.get("tool_speed_min_cause"), "round the tightest bend"
        )
        at = "" if where is None else f" at s = {where:.3f} m"
        extra.append(f"the tool slowed to {v:.1f} mm/s {cause}{at}")
    shaping = case_summary.get("shaping")
    if shaping is not None:
        extra.append(
            f"the shaping cut {shaping['limited_periods']} periods' references (peak "
            f"acceleration {shaping['peak_accel_ratio']:.2f}, speed "
            f"{shaping['peak_speed_ratio']:.2f} of the arm's limits)"
        )
    if extra:
        print("          " + "; ".join(extra))
    for e in case_summary.get("events", []):
        if e["kind"] == "plan_predicts":  # (what the plan could not avoid, in its words)
            print(f"          foreseen at {e['time_s']:.2f} s: {e['detail']}")
    unforeseen = case_summary.get("events_unforeseen") or []
    if case == "planned" and unforeseen:
        print(f"          unforeseen: {', '.join(sorted({e['kind'] for e in unforeseen}))}")
    q = case_summary.get("q7") or {}
    if q.get("travel_m"):  # (a case that moved q7: the relay's, the planned)
        said = [f"travel {q['travel_m']:.3f} m", f"{q['reversals']} reversals"]
        if q.get("reversals_per_min") is not None:
            said.append(f"{q['reversals_per_min']:.1f} a minute")
        if q.get("reversal_gap_min_s") is not None:
            said.append(f"the shortest {q['reversal_gap_min_s']:.3f} s apart")
        said.append(f"peak acceleration {q['belt_accel_peak_m_s2']:.3f} m/s^2 (measured)")
        print("          q7: " + ", ".join(said))
    lockstep = case_summary.get("lockstep")
    if lockstep is not None:
        if not lockstep["realtime"]["sched_fifo"]:
            print("          (the lockstep loop ran without real-time scheduling)")
        stop = lockstep.get("stop") or {}
        print(
            f"          lockstep: {lockstep['warning_periods']} warnings, "
            f"{lockstep['missed_periods']} missed periods; ended by {stop.get('reason')} "
            f"({stop.get('periods')} periods of decelerating stop, peak acceleration "
            f"{stop.get('peak_accel_ratio')} of the limit)"
        )


def _run_side_by_side(
    scene: Scene,
    cases: tuple[str, ...],
    config: tuple[int, int, int],
    folder: Path,
    summary: dict,
    camera: str | None,
    args: argparse.Namespace,
) -> tuple[float, float]:
    """The twin's cases each in its own process, on its own core; (simulated, wall) [s].
    Ctrl-C or SIGTERM here asks the workers to stop; each case's record comes back and
    is written however it ended, then the run fails saying how."""
    import concurrent.futures
    import multiprocessing
    from multiprocessing.managers import SyncManager

    print(f"  running {', '.join(cases)} side by side ({len(cases)} processes)")
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    manager = SyncManager(ctx=ctx)
    manager.start(_ignore_signals)  # (it must outlive the cases' records)
    try:
        with concurrent.futures.ProcessPoolExecutor(
            len(cases), mp_context=ctx, initializer=_signals_to_own_flag
        ) as pool:
            shares = manager.dict({case: 0.0 for case in cases})
            futures = {
                case: pool.submit(
                    run_twin_case,
                    str(scene.path),
                    case,
                    config,
                    str(folder),
                    shares,
                    camera,
                    getattr(args, "parts", None),
                    getattr(args, "exact_model", False),
                    _recording_settings(scene, case, args, wall_clock=False),
                    str(_parts_db(folder, args)),
                )
                for case in cases
            }
            _await_cases(futures, shares, cases)
            done = {case: f.result() for case, f in futures.items()}
    finally:
        manager.shutdown()
    wall = time.perf_counter() - t0
    simulated = 0.0
    failed = None
    for case in cases:
        simulated += done[case]["duration_s"]
        summary["real_time_factor"] = round(simulated / wall, 3)
        _report_case(folder, summary, case, done[case])
        end = done[case]["end"]
        if failed is None and end["how"] not in ("completed", "stopped"):
            failed = (case, end)
    if failed is not None:
        case, end = failed
        _finish(folder, summary, scene, ended=end["how"])
        if FLAG.raised:  # (the cases ended on it: the run says so, not as an error)
            raise SignalStopError(FLAG.why, FLAG.how)
        raise TwincellError(f"the {case} case ended by {end['reason']}")
    return simulated, wall


def _ignore_signals() -> None:
    """The manager's: the run's signals ignored (Ctrl-C at a terminal reaches the whole
    process group; the shared dict must outlive the cases)."""
    for sig in SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _signals_to_own_flag() -> None:
    """A worker's: the run's signals recorded in its own flag (a fresh one: the fork's
    copy may hold the parent's), which its case loop ends on, as the main process's
    (``shares[STOP_KEY]``) does."""
    FLAG.clear()
    for sig in SIGNALS:
        signal.signal(sig, FLAG.record)


def _await_cases(futures: dict, shares, cases: tuple[str, ...]) -> None:
    """Wait for the workers, with one progress line for both on a terminal; Ctrl-C or
    SIGTERM meanwhile is handed to the workers (``shares[STOP_KEY]``), whose cases end
    there and come back with their records."""
    import concurrent.futures

    tty = sys.stderr.isatty()
    told = False
    while not all(f.done() for f in futures.values()):
        concurrent.futures.wait(list(futures.values()), timeout=0.2)
        if FLAG.raised and not told:  # (a signal: the workers' cases end, with records)
            shares[STOP_KEY] = (FLAG.why, FLAG.how)
            print(f"\n  stopping the cases: {FLAG.why}", file=sys.stderr)
            told = True
            continue
        if tty:  # one line for both: each case's share of its path done
            parts = "  ".join(f"{c} {100 * min(shares[c], 1.0):5.1f}%" for c in cases)
            sys.stderr.write(f"\r  {parts}")
            sys.stderr.flush()
    if tty:
        sys.stderr.write("\n")


STOP_KEY = "__stop__"  # in a side-by-side run's shared dict: why the cases must stop


class _Progress:
    """A worker's progress callback: its share of the path into the shared dict; and
    where the main process asked the cases to stop, the stop (an error in the case's
    loop, which ends it with its record)."""

    def __init__(self, shares, case: str) -> None:
        self.shares, self.case = shares, case

    def __call__(self, fraction: float) -> None:
        self.shares[self.case] = fraction
        stop = self.shares.get(STOP_KEY)
        if stop is not None:
            raise StopRequestedError(*stop)


class StopRequestedError(SignalStopError):
    """The main process of a side-by-side run asked this case to stop (a signal it got:
    its words and ``how``)."""


def _run_one_by_one(
    scene: Scene,
    cases: tuple[str, ...],
    config: tuple[int, int, int],
    folder: Path,
    summary: dict,
    camera: str | None,
    args: argparse.Namespace,
    devices=None,
) -> tuple[float, float]:
    """The cases one after the other (the system case in lockstep where there is
    hardware); (simulated, wall) [s]."""
    simulated = wall = 0.0
    for case in cases:
        lockstep = devices is not None and case == cases[0]
        plant = devices if lockstep else _plant(scene, args)
        settings = _recording_settings(scene, case, args, wall_clock=lockstep)
        t0 = time.perf_counter()
        result = recorded = None
        try:
            with (
                CaseLog(folder / f"{case}.csv") as log,
                _open_recording(folder, settings, scene) as rec,
                open_parts_log(_parts_db(folder, args), folder.name, case, scene) as parts_log,
            ):
                try:
                    result = run_case(
                        scene,
                        case,
                        config,
                        log,
                        folder / "events.jsonl",
                        progress_bar(case),
                        plant,
                        camera,
                        getattr(args, "parts", None),
                        rec,
                        parts_log,
                    )
                finally:
                    recorded = rec.close() if rec is not None else None
        except BaseException as e:
            # however the case ended, its record is written, then the error goes on up
            failed = case_result_of(e)
            if failed is not None:
                _record_case(folder, summary, case, failed, plant if lockstep else None, recorded)
                _finish(folder, summary, scene, ended=failed.end_how)
            raise
        finally:
            if plant is not None and not lockstep:
                plant.close()
        wall += time.perf_counter() - t0
        simulated += result.duration_s
        if result.dynamic:
            summary["real_time_factor"] = round(simulated / wall, 3)
        _record_case(folder, summary, case, result, plant if lockstep else None, recorded)
    return simulated, wall


def _record_case(
    folder: Path, summary: dict, case: str, result, lockstep, recorded: dict | None = None
) -> None:
    """A case's record into summary.json (``lockstep``: its plant, whose figures go in;
    ``recorded``: its recording's, :meth:`twin.recording.CaseRecording.close`'s)."""
    case_summary = result.summary()
    if recorded is not None:
        case_summary["recording"] = recorded
    if lockstep is not None:
        case_summary["lockstep"] = lockstep.report()
        summary["realtime"] = case_summary["lockstep"]["realtime"]
    _report_case(folder, summary, case, case_summary)


def _plant(scene: Scene, args: argparse.Namespace):
    """A twin case's plant: the twin for a dynamic run, None (kinematic) otherwise."""
    if args.kinematic:
        return None
    from twin.plants.twin import TwinPlant

    return TwinPlant(scene, gui=args.gui)


def _lockstep_plant(scene: Scene, args: argparse.Namespace):
    """The robot named by ``--robot`` and the conveyor named by ``--conveyor`` (from the
    device registry), with the twin."""
    from twin.plants.devices import open_scene_conveyor, open_scene_robot
    from twin.plants.lockstep import LockstepPlant

    robot = conveyor = None
    try:
        if args.robot is not None:
            robot = open_scene_robot(scene, args.robot)
        if args.conveyor is not None:
            conveyor = open_scene_conveyor(scene, args.conveyor, args.clear_faults)
            conveyor.driver.open()  # the port, and the board's boot line: it answers
        return LockstepPlant(
            scene, robot, conveyor, realtime=args.realtime, priority=args.rt_priority
        )
    except BaseException:
        for device in (robot, conveyor):
            if device is not None:
                device.close()
        raise


def _finish(folder: Path, summary: dict, scene: Scene, ended: str = "completed") -> None:
    """The figures, the summary and the report. ``ended``: how the run ended (a case
    that failed: ``error``, ``interrupted``, ``terminated``; the report is still made,
    of what was logged, and ``finished`` stays false)."""
    from twin.report.figures import plot_run
    from twin.report.page import inspect_run

    summary["ended"] = ended
    write_json(folder / "summary.json", summary)
    try:
        figures = plot_run(folder, scene.control.thresholds.as_tuple())
        summary["figures"] = [p.name for p in figures]
        summary["finished"] = ended == "completed"
        write_json(folder / "summary.json", summary)
        print(f"summary: {folder / 'summary.json'}")
        print(f"report: {inspect_run(folder)}")
    except Exception as e:
        if ended == "completed":
            raise
        # a failed run's record is on disk already; its figures are a courtesy
        print(f"  (no report of the failed run: {type(e).__name__}: {e})", file=sys.stderr)


def moving_cases(scene: Scene, q7: str | None) -> tuple[str, ...]:
    """The cases that move q7 (``--q7``, else the scene's ``q7_mode``): the relay's
    ``system``, the ``planned``, or both; the first leads (in lockstep with hardware, the
    live view's)."""
    mode = q7 or scene.control.q7_mode
    return {"relay": ("system",), "planned": ("planned",), "both": ("system", "planned")}[mode]


def load_run_scene(path: str | Path, exact_model: bool = False) -> Scene:
    """The scene of a run; ``exact_model``: its twin without ``[twin.mismatch]`` (the
    bodies exactly what the controllers are told)."""
    scene = load_scene(Path(path))
    if exact_model and scene.twin is not None and scene.twin.mismatch is not None:
        scene = dataclasses.replace(scene, twin=dataclasses.replace(scene.twin, mismatch=None))
    return scene


def run_twin_case(
    scene_path: str,
    case: str,
    config: tuple[int, int, int],
    folder: str,
    shares: dict | None = None,
    camera: str | None = None,
    parts: int | None = None,
    exact_model: bool = False,
    recording: dict | None = None,
    parts_db: str | None = None,
) -> dict:
    """One case on its own twin, in a worker process: its CSV and events go into the run
    folder as in a sequential run; its progress into ``shares[case]`` (a shared dict);
    its summary comes back (``recording``: :func:`_recording_settings`' for this case)."""
    from twin.plants.twin import TwinPlant

    scene = load_run_scene(scene_path, exact_model)
    out = Path(folder)
    plant = TwinPlant(scene)
    recorded = None
    try:
        with (
            CaseLog(out / f"{case}.csv") as log,
            _open_recording(out, recording, scene) as rec,
            open_parts_log(
                None if parts_db is None else Path(parts_db), out.name, case, scene
            ) as parts_log,
        ):
            progress = None if shares is None else _Progress(shares, case)
            try:
                result = run_case(
                    scene,
                    case,
                    config,
                    log,
                    out / "events.jsonl",
                    progress,
                    plant,
                    camera,
                    parts,
                    rec,
                    parts_log,
                )
            finally:
                recorded = rec.close() if rec is not None else None
    except Exception as e:  # the case's record comes back, saying how it ended
        result = case_result_of(e)
        if result is None:
            raise
    finally:
        plant.close()
    out_summary = result.summary()
    if recorded is not None:
        out_summary["recording"] = recorded
    return out_summary


def _parts_db(folder: Path, args) -> Path:
    """The parts log the run writes (``--parts-db``, else beside the run folder)."""
    return parts_db_path(folder, getattr(args, "parts_db", None))


def _check_recording(scene: Scene, args) -> None:
    """``--mcap-hz`` and ``--live-port`` checked before anything is written."""
    if getattr(args, "mcap", False):
        from twin.recording import every_periods

        every_periods(scene.control.dt_s, args.mcap_hz)
    if getattr(args, "live", False):
        if not getattr(args, "mcap", False):
            raise TwincellError("--live serves what the recording makes: drop --no-mcap")
        if not 0 <= args.live_port <= 65535:
            raise TwincellError(f"--live-port: expected 0..65535, got {args.live_port}")


def _recording_settings(scene: Scene, case: str, args, wall_clock: bool) -> dict | None:
    """How a case is recorded (``--mcap``, ``--mcap-hz``; ``--live`` for the system
    case), as plain data a worker process takes; None: not recorded."""
    if not getattr(args, "mcap", False):
        return None
    from twin.recording import every_periods

    live = None
    if getattr(args, "live", False) and case == moving_cases(scene, getattr(args, "q7", None))[0]:
        live = (args.live_host, args.live_port)
    return {
        "case": case,
        "every": every_periods(scene.control.dt_s, args.mcap_hz),
        "live": live,
        "wall_clock": wall_clock,
    }


@contextlib.contextmanager
def _open_recording(folder: Path, settings: dict | None, scene: Scene):
    """The case's recording (:class:`twin.recording.CaseRecording`) as ``settings`` say,
    closed however the case ends; None without settings."""
    if settings is None:
        yield None
        return
    from twin.recording import CaseRecording

    rec = CaseRecording(
        scene,
        settings["case"],
        Path(folder) / f"{settings['case']}.mcap",
        settings["every"],
        settings["live"],
        settings["wall_clock"],
    )
    if rec.port is not None:
        host = settings["live"][0]
        print(f"  live view of the {settings['case']} case: ws://{host}:{rec.port} (Foxglove)")
    try:
        yield rec
    finally:
        rec.close()
