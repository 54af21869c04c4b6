"""What a study writes into its folder, after every batch: ``trials.csv`` (values,
objectives, constraints, status, seconds, worker), ``best.toml`` (the base scene with the
best values written in: ``twincell run best.toml``) and ``study.html`` (the best
objective against the trials, each value against the objective, the Pareto front for
two objectives)."""

from __future__ import annotations

import base64
import csv
import html
import io
import logging
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from twin.campaigns.studies.spec import Study, scene_with, write_scene  # noqa: E402

__all__ = ["best_trial", "write_outputs"]


def _feasible(t) -> bool:
    """Complete, and every constraint met (Optuna keeps them as ``constraints``)."""
    return t.state.name == "COMPLETE" and all(v <= 0.0 for v in t.constraints.values())


def best_trial(study: Study, optuna_study):
    """The best feasible trial (one objective), or the feasible Pareto front's first (two);
    None where no trial met the constraints."""
    ok = [t for t in optuna_study.get_trials(deepcopy=False) if _feasible(t)]
    if not ok:
        return None
    if len(study.objectives) == 1:
        sign = 1.0 if study.objectives[0].direction == "minimize" else -1.0
        return min(ok, key=lambda t: (sign * t.values[0], t.number))
    return min(_pareto(study, ok), key=lambda t: t.number)


def _pareto(study: Study, trials: list) -> list:
    signs = [1.0 if o.direction == "minimize" else -1.0 for o in study.objectives]
    v = [[s * x for s, x in zip(signs, t.values, strict=True)] for t in trials]
    return [
        t
        for i, t in enumerate(trials)
        if not any(
            all(a <= b for a, b in zip(v[j], v[i], strict=True)) and v[j] != v[i]
            for j in range(len(trials))
        )
    ]


def write_outputs(study: Study, optuna_study, folder: Path, page: bool = True) -> None:
    """trials.csv and best.toml (and with ``page``, study.html)."""
    trials = sorted(optuna_study.get_trials(deepcopy=False), key=lambda t: t.number)
    keys = [p.key for p in study.params]
    obj = [o.key for o in study.objectives]
    con = [k for k in dict.fromkeys(c.key for c in study.constraints) if k not in obj]
    with open(folder / "trials.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(
            ["number", *keys, *obj, *con, "feasible", "status", "seconds", "worker", "error"]
        )
        for t in trials:
            fig = t.user_attrs.get("figures", {})
            w.writerow(
                [
                    t.number,
                    *(t.params.get(k) for k in keys),
                    *(fig.get(k) for k in obj),
                    *(fig.get(k) for k in con),
                    _feasible(t),
                    t.state.name.lower(),
                    t.user_attrs.get("seconds"),
                    t.user_attrs.get("worker"),
                    t.user_attrs.get("error"),
                ]
            )
    best = best_trial(study, optuna_study)
    if best is not None:
        header = (
            f"The best trial ({best.number}) of study {study.name} ({study.path.name}): "
            f"{', '.join(f'{k} = {v:.6g}' for k, v in zip(obj, best.values, strict=True))}\n"
            + "\n".join(f"{k} = {best.params[k]!r}" for k in keys)
        )
        write_scene(scene_with(study, dict(best.params)), folder / "best.toml", header)
    if study.keep == "best":
        _keep_best_run(trials, best, folder)
    if page:
        if best is not None:
            _best_report(folder / "trials" / f"{best.number:05d}" / "run")
        _page(study, trials, best, folder)


def _best_report(run: Path) -> None:
    """The best trial's report, drawn once at the study's end (a trial's run leaves its
    figures out: the best is not known until the trials are told)."""
    if not (run / "summary.json").is_file() or (run / "report.html").is_file():
        return
    from twin.report.page import inspect_run

    try:
        inspect_run(run)
    except Exception as e:  # (the study's own outputs stand without it)
        logging.getLogger("twincell.study").warning(
            f"  (no report of the best trial's run: {type(e).__name__}: {e})"
        )


def _keep_best_run(trials: list, best, folder: Path) -> None:
    """``keep = "best"``: the run folders of the told trials but the best so far removed
    (each trial's scene, log and error stay; a best superseded loses its run)."""
    for t in trials:
        if t.state.name != "RUNNING" and (best is None or t.number != best.number):
            shutil.rmtree(folder / "trials" / f"{t.number:05d}" / "run", ignore_errors=True)


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return f'<img src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def _page(study: Study, trials: list, best, folder: Path) -> None:
    done = [t for t in trials if t.state.name == "COMPLETE"]
    imgs = []
    if done:
        o = study.objectives[0]
        sign = 1.0 if o.direction == "minimize" else -1.0
        fig, ax = plt.subplots(figsize=(8, 3.2), constrained_layout=True)
        xs = [t.number for t in done]
        ys = [t.values[0] for t in done]
        ax.plot(xs, ys, ".", color="#7f7f7f", label="trial")
        feas = [t for t in done if _feasible(t)]
        ax.plot(
            [t.number for t in feas],
            [t.values[0] for t in feas],
            "o",
            mfc="none",
            color="#1f77b4",
            label="meets the constraints",
        )
        run, best_so_far = [], None
        for t in sorted(feas, key=lambda t: t.number):
            v = t.values[0]
            best_so_far = v if best_so_far is None else (min if sign > 0 else max)(best_so_far, v)
            run.append((t.number, best_so_far))
        if run:
            ax.step(*zip(*run, strict=True), where="post", color="#d62728", label="best so far")
        ax.set_xlabel("trial")
        ax.set_ylabel(o.key)
        ax.legend(fontsize=8)
        imgs.append(_png(fig))
        for p in study.params:
            fig, ax = plt.subplots(figsize=(4, 3), constrained_layout=True)
            ax.plot([t.params[p.key] for t in done], ys, ".", color="#1f77b4")
            ax.set_xlabel(p.key)
            ax.set_ylabel(o.key)
            imgs.append(_png(fig))
        if len(study.objectives) == 2:
            fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
            ax.plot([t.values[0] for t in done], [t.values[1] for t in done], ".", color="#7f7f7f")
            front = sorted(_pareto(study, feas), key=lambda t: t.values[0])
            ax.plot(
                [t.values[0] for t in front],
                [t.values[1] for t in front],
                "o-",
                color="#d62728",
                label="Pareto front (feasible)",
            )
            ax.set_xlabel(study.objectives[0].key)
            ax.set_ylabel(study.objectives[1].key)
            ax.legend(fontsize=8)
            imgs.append(_png(fig))
    failed = sum(t.state.name == "FAIL" for t in trials)
    best_text = "no trial met the constraints yet"
    if best is not None:
        link = folder / "trials" / f"{best.number:05d}" / "run" / "report.html"
        ref = f' (<a href="{link.relative_to(folder)}">its report</a>)' if link.is_file() else ""
        best_text = f"best: trial {best.number}{ref}, " + ", ".join(
            f"{html.escape(k)} = {best.params[k]:.6g}"
            if isinstance(best.params[k], float)
            else f"{html.escape(k)} = {best.params[k]!r}"
            for k in best.params
        )
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>study {html.escape(study.name)}"
        "</title><style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
        "img{max-width:100%;margin:0.5em}</style></head><body>"
        f"<h1>Study {html.escape(study.name)}</h1><p>{len(trials)} trials of {study.trials} "
        f"({failed} failed), sampler {study.sampler}, seed {study.seed}, mode {study.mode}, "
        f"scene <code>{html.escape(str(study.scene))}</code>; {best_text}. The trials: "
        "<code>trials.csv</code>; the best scene: <code>best.toml</code>.</p>"
        + "".join(imgs)
        + "</body></html>"
    )
    (folder / "study.html").write_text(page, encoding="utf-8")
