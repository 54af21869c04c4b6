"""``twincell faults`` and ``twincell mismatch``: campaigns of whole runs, on local
worker processes or a Dask cluster (:mod:`twin.campaigns.executors`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from control.errors import TwincellError
from twin.cli.executors import add_executor_arguments

__all__ = ["add_faults", "add_mismatch"]


def _cmd_faults(args: argparse.Namespace) -> int:
    """The fault campaign: faults.json and faults.html."""
    from twin.campaigns.executors import cluster_executor, local_executor
    from twin.campaigns.faults.campaign import FAULTS, SHORT, realtime_workers, run_campaign
    from twin.campaigns.faults.page import faults_page
    from twin.files.scene import load_scene

    scene = load_scene(Path(args.scene))
    known = [f.name for f in FAULTS]
    faults = tuple(args.faults.split(",")) if args.faults else (SHORT if args.short else None)
    for name in faults or ():
        if name not in known:
            raise TwincellError(f"--faults: no fault {name!r}; known: {', '.join(known)}")
    points = (
        tuple(args.points.split(",")) if args.points else (("contour",) if args.short else None)
    )
    for name in points or ():
        if name not in ("approach", "contour", "switch"):
            raise TwincellError(f"--points: expected approach, contour, switch; got {name!r}")
    out = Path(args.output) if args.output else Path("runs") / f"{scene.name}-faults"
    if args.workers is not None and args.workers < 1:
        raise TwincellError(f"--workers: expected 1 or more, got {args.workers}")
    if args.cluster:
        make = cluster_executor(args.cluster)
        print(
            f"faults of {scene.name} on the Dask cluster at {args.cluster}: one run a worker "
            "at once; start each worker with --nthreads 1 on a core of its own (each run "
            "holds its period in real time)"
        )
    else:
        workers, why = realtime_workers(args.workers)
        make = local_executor(workers)
        print(f"faults of {scene.name}, {workers} run(s) at once: {why}")
    runs = run_campaign(
        scene,
        out,
        faults,
        points,
        progress=lambda s: print(f"  {s}", flush=True),
        make_executor=make,
    )
    caught = sum(r.caught for r in runs)
    for r in runs:
        mark = "caught" if r.caught else "NOT CAUGHT"
        stop = "" if r.periods_to_stop is None else f", stopped {r.periods_to_stop} periods after"
        print(f"  {r.fault:<18} {r.point:<9} {mark}{stop}: {r.detail or 'completed'}")
        for e in r.pre_empted:
            print(f"  {'':<28} (run again: an earlier attempt ended first: {e})")
    data = json.loads((out / "faults.json").read_text(encoding="utf-8"))
    print(
        f"{len(runs)} runs in {data['wall_s']:.0f} s, speed-up {data['speed_up']:.2f}x over "
        "one at a time (the runs' own times added up, over the campaign's)"
    )
    print(f"{caught} of {len(runs)} caught; {out / 'faults.json'}, {faults_page(out)}")
    return 0 if caught == len(runs) else 3


def add_faults(sub: argparse._SubParsersAction) -> None:
    """``twincell faults``."""
    p = sub.add_parser(
        "faults",
        help="the fault campaign: every fault class in lockstep with the emulated devices",
        description=(
            "Run the scene's system case in lockstep with the emulated robot and conveyor "
            "once per fault class and injection point (on the approach, on the contour, "
            "near a q7 switch), and write faults.json and faults.html: per fault and "
            "point, whether it was caught, the periods to the safe stop, the stop's peak "
            "speed and acceleration, how far the robot and the belt went after the fault, "
            "and whether every log row up to the stop is on disk. Exit code 3 when a "
            "fault was not caught. Run it before going to the real cell."
        ),
    )
    p.add_argument("scene", metavar="SCENE.toml", help="a scene with a robot controller")
    p.add_argument("-o", "--output", metavar="DIR", help="folder (default runs/NAME-faults)")
    p.add_argument("--faults", metavar="A,B", help="only these fault classes")
    p.add_argument("--points", metavar="P,Q", help="only these points: approach,contour,switch")
    p.add_argument(
        "--short", action="store_true", help="a short campaign: four classes, on the contour"
    )
    add_executor_arguments(
        p, "runs at once, at most one per two cores (the default): each is in real time"
    )
    p.set_defaults(func=_cmd_faults)


def _cmd_mismatch(args: argparse.Namespace) -> int:
    """The model-error draws: mismatch.csv, mismatch.json, mismatch.png."""
    import os

    from twin.campaigns.mismatch.campaign import run_mismatch
    from twin.campaigns.mismatch.page import mismatch_histogram
    from twin.cli.executors import executor_from_args
    from twin.files.drives import CONTROLLERS
    from twin.files.scene import load_scene

    scene = load_scene(Path(args.scene))  # (refused here, before any run)
    if args.draws < 1:
        raise TwincellError(f"--draws: expected 1 or more, got {args.draws}")
    controllers = (
        args.controllers.split(",") if args.controllers else [scene.twin.drives.controller]
    )
    for c in controllers:
        if c not in CONTROLLERS:
            raise TwincellError(
                f"--controllers: no controller {c!r}; known: {', '.join(CONTROLLERS)}"
            )
    out = Path(args.output) if args.output else Path("runs") / f"{scene.name}-mismatch"
    make, where = executor_from_args(args, os.cpu_count() or 1)
    print(
        f"mismatch of {scene.name}: the system case on the exact model and {args.draws} draws "
        f"(seeds 1..{args.draws}) for {', '.join(controllers)}, on {where}"
    )
    tty = sys.stdout.isatty()
    data = run_mismatch(
        Path(args.scene), args.draws, controllers, out, make,
        progress=lambda s: print(f"  {s}", end="\r" if tty else "\n", flush=True),
    )  # fmt: skip
    if tty:
        print()
    fig = data["figure"]
    print(f"{fig} per controller (mm):")
    print(f"  {'controller':<16} {'exact':>7} {'worst':>7} {'seed':>5} {'median':>7} {'best':>7} "
          f"{'stdev':>7}  worst/exact  not completed")  # fmt: skip
    for name, c in data["controllers"].items():

        def f(v):
            return "-" if v is None else f"{v:.3f}"

        ratio = f"{c['worst'] / c['exact']:.2f}x" if c["worst"] and c["exact"] else "-"
        print(
            f"  {name:<16} {f(c['exact']):>7} {f(c['worst']):>7} {c['worst_seed'] or '-':>5} "
            f"{f(c['median']):>7} {f(c['best']):>7} {f(c['stdev']):>7}  {ratio:>11}  "
            f"{', '.join(map(str, c['not_completed'])) or 'none'}"
        )
    png = mismatch_histogram(data, out / "mismatch.png")
    print(
        f"{len(data['runs'])} runs in {data['wall_s']:.0f} s, speed-up {data['speed_up']:.2f}x "
        f"over one at a time; {out / 'mismatch.csv'}, {png}"
    )
    return 0


def add_mismatch(sub: argparse._SubParsersAction) -> None:
    """``twincell mismatch``."""
    p = sub.add_parser(
        "mismatch",
        help="tracking when the twin's bodies are not what its controllers are told",
        description=(
            "Run the scene's system case on the twin with its exact model, and over N "
            "draws of its [twin.mismatch] (link masses and inertias, friction, motor "
            "resistances and a payload drawn within the scene's bounds, seeds 1..N), for "
            "each joint controller asked; print per controller the exact model's D and the "
            "draws' worst, median, best and spread, and write mismatch.csv (a row a run), "
            "mismatch.json and mismatch.png (a histogram). The figure is D_part (the tool "
            "against the parts' true edges) where the scene has parts, else D on the path."
        ),
    )
    p.add_argument("scene", metavar="SCENE.toml")
    p.add_argument("--draws", type=int, default=20, metavar="N", help="draws (default 20)")
    p.add_argument(
        "--controllers",
        metavar="A,B",
        help="joint controllers: pid_dob, computed_torque (default: the scene's)",
    )
    p.add_argument("-o", "--output", metavar="DIR", help="folder (default runs/NAME-mismatch)")
    add_executor_arguments(p, "local worker processes (default: one a core)")
    p.set_defaults(func=_cmd_mismatch)
