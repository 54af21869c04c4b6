"""The contour-tracking report of a run folder: one self-contained HTML page (figures
embedded) and the figures as PNG, made from the folder's CSV files, so it works on an
interrupted run too (with what was logged up to the stop)."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from control.errors import TwincellError
from twin.report.data import CASES, read_case_csvs, read_events, run_scene
from twin.report.figures import report_figures

__all__ = ["inspect_run"]


def _embed(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(path.name)}">'


_COLUMNS = (
    "case",
    "end",
    "D max [mm]",
    "D rms [mm]",
    "D on the contour, max [mm]",
    "D on the contour, rms [mm]",
    "D from the robot's feedback, max / on the contour [mm]",
    "q7 range [m]",
    "events",
)


def inspect_run(folder: Path) -> Path:
    """Write ``report.html`` (and its figures as PNG) into the run folder; returns its path.

    Raises:
        TwincellError: the folder is not a run folder.
    """
    folder = Path(folder)
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise TwincellError(f"{folder}: not a run folder (no summary.json)")
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    data = read_case_csvs(folder)
    figures = report_figures(folder, data, read_events(folder), run_scene(summary), summary)
    existing = [folder / n for n in summary.get("figures", []) if (folder / n).is_file()]
    camera = sorted(folder.glob("*_camera_overlay.png")) + sorted(
        folder.glob("*_twin_vs_camera.png")  # a real camera's frame under the twin's copy
    )
    out = folder / "report.html"
    out.write_text(_page(summary, camera, figures + existing), encoding="utf-8")
    return out


def _case_row(case: str, c: dict | None) -> str:
    """The case's line of the table."""
    if c is None:
        return f"<tr><td>{case}</td><td colspan=8>not run (interrupted before it)</td></tr>"
    kinds = ", ".join(f"{k} x{len(v)}" for k, v in c.get("events_by_kind", {}).items()) or "none"
    end = "completed" if c.get("completed") else f"stopped at {c.get('stopped_at_s')} s"
    values = (
        case,
        end,
        c.get("D_max_mm", ""),
        c.get("D_rms_mm", ""),
        c.get("D_contour_max_mm", ""),
        c.get("D_contour_rms_mm", ""),
        "-"
        if c.get("D_robot_max_mm") is None
        else f"{c['D_robot_max_mm']} / {c.get('D_robot_contour_max_mm')}",
        c.get("q7_range_m", ""),
        kinds,
    )
    return "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in values) + "</tr>"


def _page(summary: dict, camera: list[Path], figures: list[Path]) -> str:
    """The report's HTML."""
    rows = [_case_row(case, summary.get("cases", {}).get(case)) for case in CASES]
    state = (
        "finished" if summary.get("finished") else "interrupted: the report shows what was logged"
    )
    twin = summary.get("twin", {})
    name = html.escape(str(summary.get("scene_name", "")))
    scene_file = html.escape(str(summary.get("scene", "")))
    mode = html.escape(str(summary.get("mode", "")))
    controller = html.escape(str(twin.get("controller", "none (kinematic run)")))
    header = "".join(f"<th>{h}</th>" for h in _COLUMNS)
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>twincell report: {name}</title>
<style>body {{ font-family: sans-serif; max-width: 1150px; margin: 2em auto; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 4px 8px; }}
img {{ max-width: 100%; margin: 1em 0; }}</style></head><body>
<h1>Contour tracking: {name}</h1>
<p>Scene <code>{scene_file}</code>, mode {mode},
K = {summary.get("config")}, thresholds {summary.get("thresholds")}, v7 {summary.get("v7_m_s")} m/s,
deadband {summary.get("deadband")}; run {html.escape(state)}.</p>
<p>Controller: {controller};
supply {twin.get("supply_V", "-")} V; real-time factor {summary.get("real_time_factor", "-")}.</p>
<table><tr>{header}</tr>
{"".join(rows)}</table>
{"".join(_embed(p) for p in camera)}
{"".join(_embed(p) for p in figures)}
</body></html>
"""
    return page
