"""The contour-tracking report of a run folder: one self-contained HTML page (figures
embedded) and the figures as PNG, made from the folder's CSV files, so it works on an
interrupted run too (with what was logged up to the stop).

The page opens with the answer: per case and part, pass or fail against the scene's
``[inspection] tolerance_mm``, with the end-to-end figure (the tool against the part's
true edge, ``D_part``) and its budget; then the parts with the tool; then the cases'
numbers, the camera's pictures (thumbnails, each opening the full-size file) and the
other figures."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import cv2

from control.errors import TwincellError
from twin.report.data import read_case_csvs, read_events, scene_of_run
from twin.report.drawings import drawings_section, profile_figures
from twin.report.figures import report_figures
from twin.report.tables import (
    _CASE_COLUMNS,
    _case_row,
    _foreseen_table,
    _q7_table,
    _recordings,
    _verdict_table,
    verdicts,
)

__all__ = ["inspect_run", "verdicts"]

_THUMB_PX = 360


def _embed(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(path.name)}">'


def _thumbnail(path: Path) -> str:
    """A small copy embedded, opening the full-size file of the folder."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        return ""
    scale = _THUMB_PX / max(img.shape[1], 1)
    small = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    ok, png = cv2.imencode(".png", small)
    data = base64.b64encode(png.tobytes()).decode("ascii") if ok else ""
    name = html.escape(path.name)
    return (
        f'<a href="{name}" title="{name}: full size"><img class="thumb" '
        f'src="data:image/png;base64,{data}" alt="{name}"></a>'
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
    figures = report_figures(folder, data, read_events(folder), scene_of_run(summary), summary)
    figures += profile_figures(folder, summary)
    existing = [folder / n for n in summary.get("figures", []) if (folder / n).is_file()]
    camera = (
        sorted(folder.glob("*_camera.png"))
        + sorted(folder.glob("*_camera_overlay.png"))
        + sorted(folder.glob("*_twin_vs_camera.png"))  # a real camera's frame under the copy
    )
    out = folder / "report.html"
    out.write_text(_page(summary, camera, figures + existing), encoding="utf-8")
    return out


def _page(summary: dict, camera: list[Path], figures: list[Path]) -> str:
    """The report's HTML."""
    run_cases = summary.get("run_cases") or ["held", "system"]  # (older runs: the two)
    rows = [_case_row(case, summary.get("cases", {}).get(case)) for case in run_cases]
    state = (
        "finished" if summary.get("finished") else "interrupted: the report shows what was logged"
    )
    twin = summary.get("twin", {})
    name = html.escape(str(summary.get("scene_name", "")))
    scene_file = html.escape(str(summary.get("scene", "")))
    mode = html.escape(str(summary.get("mode", "")))
    controller = html.escape(str(twin.get("controller", "none (kinematic run)")))
    mismatch = twin.get("mismatch")
    model = (
        "exact (the bodies are what the controllers are told)"
        if mismatch is None
        else f"mismatched, draw of seed {mismatch.get('seed')} (summary.json: twin.mismatch)"
    )
    header = "".join(f"<th>{h}</th>" for h in _CASE_COLUMNS)
    sentence, verdict = _verdict_table(summary)
    contour = [p for p in figures if p.name.startswith("report_contour")]
    profiles = [p for p in figures if p.name.startswith("report_profile")]
    others = [p for p in figures if p not in contour and p not in profiles]
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>twincell report: {name}</title>
<style>body {{ font-family: sans-serif; max-width: 1150px; margin: 2em auto; }}
table {{ border-collapse: collapse; margin: 0.5em 0; }}
td, th {{ border: 1px solid #ccc; padding: 4px 8px; }}
img {{ max-width: 100%; margin: 1em 0; }} img.thumb {{ width: {_THUMB_PX}px; margin: 0.3em; }}
b.pass {{ color: #1e7b34; }} b.fail {{ color: #c0392b; }} p.warn {{ color: #c0392b; }}
</style></head><body>
<h1>Contour tracking: {name}</h1>
<p>{html.escape(sentence)} Run {html.escape(state)}.</p>
{verdict}
<p>Judged: the largest distance of the tool from the part's real edge, less the tool's
offset and height (D_part), against the tolerance. Its budget: vision, the contour found
against the real outline; path, the tool path against the contour found; tracking, the
tool against its path (D). In hardware runs, the robot's own tool against the edge the
camera saw.</p>
<h2>The parts and the tool</h2>
{"".join(_embed(p) for p in contour) or "<p>No part in this scene.</p>"}
{drawings_section(summary, profiles)}
{"".join(_embed(p) for p in profiles)}
<h2>The cases</h2>
<p>Scene <code>{scene_file}</code>, mode {mode},
K = {summary.get("config")}, thresholds {summary.get("thresholds")}, v7 {summary.get("v7_m_s")} m/s,
deadband {summary.get("deadband")}.</p>
<p>Controller: {controller}; model {html.escape(model)};
supply {twin.get("supply_V", "-")} V; real-time factor {summary.get("real_time_factor", "-")}.</p>
<table id="cases"><tr>{header}</tr>
{"".join(rows)}</table>
{_q7_table(summary)}
{_foreseen_table(summary)}
{"<h2>The camera</h2><p>" + "".join(_thumbnail(p) for p in camera) + "</p>" if camera else ""}
{_recordings(summary)}
<h2>Figures</h2>
{"".join(_embed(p) for p in others)}
<script>
// Says at the top when an image of the page did not load (and marks the count on the
// body, which a test reads).
window.addEventListener("load", () => {{
  const all = Array.from(document.images);
  const bad = all.filter((i) => !(i.complete && i.naturalWidth > 0));
  document.body.dataset.images = String(all.length);
  document.body.dataset.broken = String(bad.length);
  if (bad.length) {{
    const p = document.createElement("p");
    p.className = "warn";
    p.textContent = bad.length + " image(s) did not load: " + bad.map((i) => i.alt).join(", ");
    document.body.prepend(p);
  }}
}});
</script>
</body></html>
"""
    return page
