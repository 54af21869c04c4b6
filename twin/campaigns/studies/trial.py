"""One trial of a study, in a worker process of its own (a local pool's or a Dask
worker's): the scene with the trial's values written into its folder, the whole pipeline
run on it (the twin's camera, the vision, the path, the run: :func:`twin.run_scene`,
without the report's figures unless asked, with its own PyBullet client), and its figures
read back from the run's summary.json. Workers know nothing of Optuna: a trial is plain
data in and plain data out."""

from __future__ import annotations

import contextlib
import json
import logging
import shutil
import time
import traceback
from pathlib import Path

__all__ = ["run_trial"]


def run_trial(task: dict) -> dict:
    """``task``: ``number``, ``values`` (scene key -> value), ``scene_data`` (the base's
    tables), ``mode``, ``folder`` (the trial's), ``keys`` (the summary keys to read),
    ``keep`` (its run folder kept), ``report`` (optional: its figures and report.html
    drawn; off by default). Returns ``number``, ``status`` (``complete`` or ``failed``),
    ``figures`` (summary key -> value), ``error``, ``seconds``, ``worker``."""
    from control.errors import TwincellError
    from twin import RunOptions, run_scene
    from twin.campaigns.executors import worker_id
    from twin.campaigns.studies.keys import summary_value, with_values
    from twin.campaigns.studies.spec import write_scene

    t0 = time.perf_counter()
    folder = Path(task["folder"])
    folder.mkdir(parents=True, exist_ok=True)
    out = {
        "number": task["number"],
        "worker": worker_id(),
        "figures": {},
        "error": None,
    }
    try:
        data = with_values(task["scene_data"], task["values"])
        header = "\n".join(
            f"study trial {task['number']}: {k} = {v!r}" for k, v in task["values"].items()
        )
        scene = write_scene(data, folder / "scene.toml", header)
        options = RunOptions(
            kinematic=task["mode"] == "kinematic",
            jobs=1,
            mcap=False,
            parts_db=folder / "parts.sqlite",
            report=bool(task.get("report", False)),
        )
        summary_file = folder / "run" / "summary.json"
        with _lines_into(folder / "run.log"):
            try:
                run_scene(scene, folder / "run", options)
            except TwincellError as e:  # (the run's record, if it wrote one, is read)
                if not summary_file.is_file():
                    raise RuntimeError(f"the run wrote no summary: {e}") from e
        summary = json.loads(summary_file.read_text())
        cases = summary.get("cases", {})
        # a case the run never reached (it ended in an earlier one): its figures null, so
        # its constraints are unmet and the sampler still learns from the cases it ran
        absent = sorted({k.partition(".")[0] for k in task["keys"]} - set(cases))
        out["figures"] = {
            k: None if k.partition(".")[0] in absent else summary_value(summary, k)
            for k in task["keys"]
        }
        out["status"] = "complete"
        if absent:
            why = [
                c["end"]["reason"]
                for c in cases.values()
                if (c.get("end") or {}).get("how") == "error" and c["end"].get("reason")
            ]
            out["error"] = (
                f"the run ended before its {', '.join(absent)} case"
                f"{'s' if len(absent) > 1 else ''}: {why[-1] if why else summary.get('ended')}"
            )
    except Exception as e:  # the trial fails, the study goes on
        out["status"] = "failed"
        out["error"] = f"{type(e).__name__}: {e}"
        (folder / "error.txt").write_text(traceback.format_exc(), encoding="utf-8")
    finally:
        if not task["keep"]:
            shutil.rmtree(folder / "run", ignore_errors=True)
    out["seconds"] = round(time.perf_counter() - t0, 3)
    return out


@contextlib.contextmanager
def _lines_into(path: Path):
    """The run's lines (the ``twincell`` loggers') into the file ``path`` while inside."""
    logger = logging.getLogger("twincell")
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(message)s"))
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        handler.close()
