"""``twincell mismatch``: tracking on the twin when its bodies are not what its
controllers are told. The scene's system case runs on the exact model (the yardstick)
and over N draws of ``[twin.mismatch]`` (seeds 1..N: link masses and inertias, friction,
motor resistances, a payload, each drawn within the scene's bounds), for each joint
controller asked; each run is one task on an executor (:mod:`twin.campaigns.executors`), and a
run's figures depend only on its scene, controller and seed, never on where it ran.

Written as the runs finish: ``mismatch.csv`` (a row a run; in the campaign's order at
the end), and at the end
``mismatch.json`` (per controller: the exact model's D, the draws' worst, median, best,
spread and the worst's seed, the draws that did not complete) for the page's histogram.
"""

from __future__ import annotations

import csv
import dataclasses
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from twin.runfolder.layout import write_json

__all__ = ["FIGURES", "mismatch_task", "run_mismatch", "scene_with_draw", "summarize"]

FIGURES = ("D_max_mm", "D_contour_max_mm", "D_part_max_mm")
"""The figures of each run: D over the whole path, on the contours, against the parts'
true edges (the last two where the scene has parts)."""

_COLUMNS = ("controller", "seed", "completed", *FIGURES, "events", "seconds", "worker", "error")


def scene_with_draw(path: str, controller: str, seed: int | None):
    """The scene at ``path`` with ``controller`` and the mismatch draw ``seed`` (None: the
    exact model)."""
    from twin.files.drives import ModelMismatch
    from twin.files.scene import load_scene

    scene = load_scene(Path(path))
    drives = dataclasses.replace(scene.twin.drives, controller=controller)
    base = scene.twin.mismatch or ModelMismatch()
    mismatch = None if seed is None else dataclasses.replace(base, seed=seed)
    twin = dataclasses.replace(scene.twin, drives=drives, mismatch=mismatch)
    return dataclasses.replace(scene, twin=twin)


def mismatch_task(task: dict) -> dict:
    """One run of the system case: ``scene`` (its file), ``controller``, ``seed`` (None:
    the exact model). Returns its figures, how it ended, ``seconds`` and ``worker``."""
    from twin import initial_config, run_case
    from twin.campaigns.executors import worker_id
    from twin.plants.twin import TwinPlant

    t0 = time.perf_counter()
    out = {
        "controller": task["controller"],
        "seed": task["seed"],
        "worker": worker_id(),
        "error": None,
    }
    try:
        scene = scene_with_draw(task["scene"], task["controller"], task["seed"])
        plant = TwinPlant(scene)
        try:
            res = run_case(scene, "system", initial_config(scene), plant=plant).summary()
        finally:
            plant.close()
        out["completed"] = res["completed"]
        out.update({k: res.get(k) for k in FIGURES})
        out["events"] = " ".join(f"{k} x{len(v)}" for k, v in res["events_by_kind"].items())
    except Exception as e:  # the run failed: recorded, the campaign goes on
        out.update({"completed": False, "error": f"{type(e).__name__}: {e}"})
    out["seconds"] = round(time.perf_counter() - t0, 2)
    return out


def _lost(task: dict, why: str) -> dict:
    return {"controller": task["controller"], "seed": task["seed"], "completed": False,
            "error": why, "seconds": None, "worker": None}  # fmt: skip


def summarize(rows: list[dict], figure: str) -> dict:
    """Per controller: the exact model's ``figure`` and the draws' worst, median, best,
    standard deviation, the worst's seed, the draws that did not complete."""
    out = {}
    for c in dict.fromkeys(r["controller"] for r in rows):
        exact = next((r for r in rows if r["controller"] == c and r["seed"] is None), None)
        draws = [r for r in rows if r["controller"] == c and r["seed"] is not None]
        d = [r for r in draws if r.get(figure) is not None]
        worst = max(d, key=lambda r: r[figure]) if d else None
        values = [r[figure] for r in d]
        out[c] = {
            "exact": None if exact is None else exact.get(figure),
            "draws": len(draws),
            "worst": None if worst is None else worst[figure],
            "worst_seed": None if worst is None else worst["seed"],
            "median": statistics.median(values) if values else None,
            "best": min(values) if values else None,
            "stdev": statistics.stdev(values) if len(values) > 1 else None,
            "not_completed": sorted(r["seed"] for r in draws if not r["completed"]),
            "values": values,
        }
    return out


def run_mismatch(
    scene_path: Path,
    draws: int,
    controllers: list[str],
    folder: Path,
    make_executor,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The exact model and ``draws`` draws for each controller; writes ``mismatch.csv``
    as runs finish and ``mismatch.json``; returns the latter's contents."""
    from twin.campaigns.executors import TaskRunner

    folder.mkdir(parents=True, exist_ok=True)
    scene = str(Path(scene_path).resolve())
    tasks = [
        {"scene": scene, "controller": c, "seed": s}
        for c in controllers
        for s in [None, *range(1, draws + 1)]
    ]
    rows: list[dict] = []
    t0 = time.monotonic()
    with open(folder / "mismatch.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, _COLUMNS, extrasaction="ignore")
        w.writeheader()
        f.flush()

        def done(row: dict) -> None:
            rows.append(row)
            w.writerow(row)
            f.flush()  # (a stopped campaign keeps the runs it did)
            if progress is not None:
                progress(f"{len(rows)}/{len(tasks)} runs")

        runner = TaskRunner(
            make_executor, mismatch_task, lambda t: (t["controller"], t["seed"]), _lost
        )
        try:
            runner.run(tasks, done)
        finally:
            runner.close()
    wall = time.monotonic() - t0
    order = {(t["controller"], t["seed"]): i for i, t in enumerate(tasks)}
    rows.sort(key=lambda r: order[(r["controller"], r["seed"])])
    with open(folder / "mismatch.csv", "w", newline="", encoding="utf-8") as f:  # (in order)
        w = csv.DictWriter(f, _COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    figure = (
        "D_part_max_mm" if any(r.get("D_part_max_mm") is not None for r in rows) else "D_max_mm"
    )
    busy = sum(r["seconds"] or 0.0 for r in rows)
    data = {
        "format": "twincell-mismatch/1",
        "scene": scene,
        "draws": draws,
        "figure": figure,
        "wall_s": round(wall, 1),
        "speed_up": round(busy / wall, 2) if wall > 0 else None,
        "controllers": summarize(rows, figure),
        "runs": rows,
    }
    write_json(folder / "mismatch.json", data)
    return data
