"""``twincell run``: a scene's cases on the twin (side by side in two processes where
there are two cores), or in lockstep with the robot and the conveyor, into a run folder;
then its figures and its report."""

from __future__ import annotations

import argparse
import os
import sys
from datetime import datetime
from pathlib import Path

from control.errors import TwincellError

__all__ = ["run_scene", "run_twin_case"]


def _new_run_folder(scene_name: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{scene_name}-{stamp}"
    folder, n = base, 1
    while folder.exists():
        n += 1
        folder = base.with_name(f"{base.name}-{n}")
    return folder


def run_scene(args: argparse.Namespace) -> int:
    """``twincell run``: the held-q7 baseline and the system, into a run folder (the
    arguments as :func:`twin.cli.build_parser` makes them)."""
    import time

    from twin.kinematic import CASES, initial_config, progress_bar, run_case
    from twin.plots import plot_run
    from twin.runlog import CaseLog, write_json
    from twin.scene import load_scene

    scene = load_scene(Path(args.scene))
    config = initial_config(scene)
    dynamic = not args.kinematic
    if dynamic and scene.twin is None:
        raise TwincellError(
            f"{scene.path}: a dynamic run needs the scene's [drives] table; add it, "
            "or run with --kinematic"
        )
    folder = Path(args.output) if args.output else _new_run_folder(scene.name)
    folder.mkdir(parents=True, exist_ok=True)
    events_file = folder / "events.jsonl"
    events_file.write_text("", encoding="utf-8")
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
        "finished": False,
        "cases": {},
    }
    if dynamic:
        from twin.drives import CONTROLLER_NAME, Q7_PI_NAME

        d = scene.twin.drives
        summary["twin"] = {
            "controller": CONTROLLER_NAME + (f"; {Q7_PI_NAME}, {d.q7_pi}" if d.q7_pi else ""),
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
    write_json(folder / "summary.json", summary)
    print(f"scene {scene.name}: K = {config}, run folder {folder}")
    simulated = wall = 0.0
    cases = CASES
    hardware = bool(args.robot or args.conveyor)
    if hardware:
        if not dynamic:
            raise TwincellError("--robot and --conveyor need the twin: drop --kinematic")
        # On hardware only the system case runs (the held case drives the arm into its
        # limits by design); it runs in lockstep with the twin.
        cases = ("held", "system") if args.held else ("system",)
        summary["robot"] = args.robot
        summary["conveyor"] = args.conveyor
    jobs = args.jobs if args.jobs is not None else min(2, os.cpu_count() or 1)
    parallel = dynamic and not hardware and not args.gui and len(cases) > 1 and jobs > 1

    def report(case: str, case_summary: dict) -> None:
        """Into summary.json (rewritten), and a line on the terminal."""
        summary["cases"][case] = case_summary
        write_json(folder / "summary.json", summary)
        kinds = (
            ", ".join(f"{k} x{len(v)}" for k, v in case_summary["events_by_kind"].items()) or "none"
        )
        end = (
            f"completed in {case_summary['duration_s']:.2f} s"
            if case_summary["completed"]
            else f"stopped at {case_summary['stopped_at_s']:.3f} s"
        )
        deviation = (
            f", D max {case_summary['D_max_mm']:.3f} mm rms {case_summary['D_rms_mm']:.3f} mm"
            if dynamic
            else ""
        )
        if dynamic and case_summary["D_contour_max_mm"] is not None:
            deviation += (
                f" (on the contours: max {case_summary['D_contour_max_mm']:.3f} mm, "
                f"rms {case_summary['D_contour_rms_mm']:.3f} mm)"
            )
        lo, hi = case_summary["q7_range_m"]
        print(f"  {case:<6}: {end}, events: {kinds}, q7 in [{lo:+.3f}, {hi:+.3f}] m{deviation}")

    if parallel:
        # The cases are independent: each in its own process, on its own core.
        import concurrent.futures
        import multiprocessing

        print(f"  running {', '.join(cases)} side by side ({len(cases)} processes)")
        t0 = time.perf_counter()
        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        with (
            ctx.Manager() as manager,
            concurrent.futures.ProcessPoolExecutor(len(cases), mp_context=ctx) as pool,
        ):
            shares = manager.dict({case: 0.0 for case in cases})
            futures = {
                case: pool.submit(run_twin_case, str(scene.path), case, config, str(folder), shares)
                for case in cases
            }
            tty = sys.stderr.isatty()
            while not all(f.done() for f in futures.values()):
                concurrent.futures.wait(list(futures.values()), timeout=0.5)
                if tty:  # one line for both: each case's share of its path done
                    parts = "  ".join(f"{c} {100 * min(shares[c], 1.0):5.1f}%" for c in cases)
                    sys.stderr.write(f"\r  {parts}")
                    sys.stderr.flush()
            if tty:
                sys.stderr.write("\n")
            done = {case: f.result() for case, f in futures.items()}
        wall = time.perf_counter() - t0
        for case in cases:
            simulated += done[case]["duration_s"]
            summary["real_time_factor"] = round(simulated / wall, 3)
            report(case, done[case])
    for case in () if parallel else cases:
        plant = None
        if hardware and case == "system":
            plant = _lockstep_plant(scene, args.robot, args.conveyor)
        elif dynamic:
            from twin.dynamic import TwinPlant

            plant = TwinPlant(scene, gui=args.gui)
        t0 = time.perf_counter()
        try:
            with CaseLog(folder / f"{case}.csv") as log:
                result = run_case(
                    scene, case, config, log, events_file, progress_bar(case), plant=plant
                )
        finally:
            if plant is not None:
                plant.close()
        wall += time.perf_counter() - t0
        simulated += result.duration_s
        case_summary = result.summary()
        if hardware and case == "system":
            case_summary["lockstep"] = plant.report()
        if dynamic:
            summary["real_time_factor"] = round(simulated / wall, 3)
        report(case, case_summary)
    if dynamic:
        print(f"  real-time factor {simulated / wall:.2f} (simulated s per wall s)")
    figures = plot_run(folder, c.thresholds.as_tuple())
    summary["finished"] = True
    summary["figures"] = [p.name for p in figures]
    write_json(folder / "summary.json", summary)
    from twin.report import inspect_run

    print(f"summary: {folder / 'summary.json'}")
    print(f"report: {inspect_run(folder)}")
    return 0


def run_twin_case(
    scene_path: str,
    case: str,
    config: tuple[int, int, int],
    folder: str,
    shares: dict | None = None,
) -> dict:
    """One case on its own twin, in a worker process: its CSV and events go into the run
    folder as in a sequential run; its progress into ``shares[case]`` (a shared dict);
    its summary comes back."""
    from twin.dynamic import TwinPlant
    from twin.kinematic import run_case
    from twin.runlog import CaseLog
    from twin.scene import load_scene

    scene = load_scene(Path(scene_path))
    out = Path(folder)
    plant = TwinPlant(scene)
    try:
        with CaseLog(out / f"{case}.csv") as log:
            progress = None if shares is None else (lambda f: shares.__setitem__(case, f))
            result = run_case(scene, case, config, log, out / "events.jsonl", progress, plant=plant)
    finally:
        plant.close()
    return result.summary()


def _lockstep_plant(scene, robot_uri: str | None, conveyor_uri: str | None):
    """The robot named by ``--robot`` (melfa://HOST:PORT, or emulator) and the conveyor
    named by ``--conveyor`` (serial://DEVICE?baud=N, or emulator), with the twin."""
    from hardware.conveyor import ConveyorLink, parse_serial_uri
    from hardware.melfa import MelfaLink
    from twin.lockstep import LockstepPlant, conveyor_emulator_for, emulator_for

    dt = scene.control.dt_s
    link = emulator = conveyor = belt = None
    try:
        if robot_uri == "emulator":
            emulator = emulator_for(scene)
            link = MelfaLink(*emulator.address, period_s=dt)
        elif robot_uri is not None:
            if not robot_uri.startswith("melfa://") or ":" not in robot_uri[8:]:
                raise TwincellError(
                    f"--robot: expected melfa://HOST:PORT or emulator, got {robot_uri!r}"
                )
            host, port = robot_uri[8:].rsplit(":", 1)
            link = MelfaLink(host, int(port), period_s=dt)
        if conveyor_uri == "emulator":
            belt = conveyor_emulator_for(scene)
            conveyor = ConveyorLink(belt.port, period_s=dt)
        elif conveyor_uri is not None:
            device, baud = parse_serial_uri(conveyor_uri)
            conveyor = ConveyorLink(device, baud, period_s=dt)
        return LockstepPlant(
            scene, link, emulator=emulator, conveyor=conveyor, conveyor_emulator=belt
        )
    except BaseException:
        for thing in (emulator, belt):
            if thing is not None:
                thing.close()
        raise
