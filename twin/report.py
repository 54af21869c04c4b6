"""The contour-tracking report of a run folder: one self-contained HTML page (figures
embedded) and the figures as PNG, made from the folder's CSV files, so it works on an
interrupted run too (with what was logged up to the stop)."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from control.errors import TwincellError  # noqa: E402
from twin.plots import _events, _mark_events, _read_csv, save_figure  # noqa: E402

__all__ = ["inspect_run"]

_CASES = ("held", "system")


def _scene(summary: dict):
    """The run's scene, when its file is still there (else None)."""
    from twin.scene import load_scene

    try:
        return load_scene(Path(summary["scene"]))
    except (KeyError, OSError, TwincellError):
        return None


def _limits(scene) -> tuple[list[float], list[float]] | None:
    """q1..q6 limits [rad]."""
    if scene is None:
        return None
    return list(scene.limits.lower[:6]), list(scene.limits.upper[:6])


def _outline_path_frame(scene, index: int, q7_arrive_m: float) -> np.ndarray | None:
    """Part ``index``'s outline in the path frame [m], closed; on a conveyor it arrived
    at its place with the belt at ``q7_arrive_m``."""
    if scene is None or index >= len(scene.parts):
        return None
    placed = scene.parts[index]
    ring = np.asarray(placed.part.polygon.exterior.coords)
    c, s = np.cos(placed.yaw_rad), np.sin(placed.yaw_rad)
    xy = ring @ np.array([[c, s], [-s, c]]) + np.asarray(placed.position_m[:2])
    base = np.column_stack([xy, np.full(len(xy), placed.position_m[2])])
    R = np.asarray(scene.axis.R_base_path)
    shift = np.asarray(scene.axis.p_base_path_m, dtype=float)
    if scene.axis.kind == "conveyor":
        shift = shift + q7_arrive_m * np.asarray(scene.axis.direction)
    return (base - shift) @ R


def _q7_arrive(summary: dict, part: int) -> float:
    """The belt's q7 when part ``part`` (from 1) arrived, from the run's captures."""
    for case in ("system", "held"):
        for cap in summary.get("cases", {}).get(case, {}).get("captures", []):
            if cap.get("part") == part:
                return float(cap.get("q7_arrive_m", 0.0))
    return 0.0


def _contour_figures(folder: Path, data: dict, scene, summary: dict) -> list[Path]:
    """Per part: its outline, the reference contour and the actual tool along it with the
    deviation magnified and coloured (left), and D along the contour's arc length for
    both cases (right)."""
    parts = set()
    for case in _CASES:
        cols = data[case]
        if cols and "contour_part" in cols and "D_mm" in cols:
            parts |= {int(v) for v in cols["contour_part"] if np.isfinite(v) and v > 0}
    out = []
    for n in sorted(parts):
        fig, (axp, axd) = plt.subplots(1, 2, figsize=(13, 5.2))
        outline = _outline_path_frame(scene, n - 1, _q7_arrive(summary, n))
        if outline is not None:
            axp.fill(outline[:, 0] * 1000, outline[:, 1] * 1000, color="0.88", label="part")
        D_all = []
        for case in _CASES:
            cols = data[case]
            if not cols or "contour_part" not in cols:
                continue
            on = cols["contour_part"] == n
            if on.any():
                D_all.append(np.nan_to_num(cols["D_mm"][on]))
        top = max([float(np.max(d)) for d in D_all if len(d)] + [0.05])
        # each case's deviation magnified so that its 99th percentile shows as 4 % of
        # the part's size (the colour gives its value)
        drawn = False
        for case, marker in (("system", "o"), ("held", "x")):
            cols = data[case]
            if not cols or "contour_part" not in cols:
                continue
            on = cols["contour_part"] == n
            if not on.any():
                continue
            rx, ry = cols["x_m"][on] * 1000, cols["y_m"][on] * 1000
            ax_, ay_ = cols["x_act_m"][on] * 1000, cols["y_act_m"][on] * 1000
            D = np.nan_to_num(cols["D_mm"][on])
            size = max(np.ptp(rx), np.ptp(ry), 1.0)
            gain = 0.04 * size / max(float(np.percentile(D, 99)), 0.01)
            if not drawn:
                drawn = True
                axp.plot(rx, ry, color="k", lw=0.8, label="reference contour")
            sc = axp.scatter(
                rx + gain * (ax_ - rx),
                ry + gain * (ay_ - ry),
                c=D,
                s=3 if case == "system" else 6,
                marker=marker,
                cmap="viridis",
                vmin=0.0,
                vmax=top,
                label=f"{case}: actual tool, deviation magnified x{gain:.0f}",
            )
            s = cols["s_m"][on]
            axd.plot((s - s[0]) * 1000, D, lw=1.0, label=case)
        if not drawn:
            plt.close(fig)
            continue
        fig.colorbar(sc, ax=axp, label="D [mm]")
        axp.set_aspect("equal", adjustable="datalim")
        axp.set_xlabel("x [mm] (path frame)")
        axp.set_ylabel("y [mm]")
        axp.set_title(f"part {n}: the tool on its contour")
        axp.legend(loc="upper right", fontsize=8)
        axp.grid(alpha=0.3)
        axd.set_xlabel("arc length along the contour [mm]")
        axd.set_ylabel("D [mm]")
        axd.set_yscale("symlog", linthresh=0.1)
        axd.set_title(f"part {n}: deviation along the contour")
        axd.legend(fontsize=8)
        axd.grid(alpha=0.3, which="both")
        out.append(save_figure(fig, folder / f"report_contour_part{n}.png"))
    return out


def _path_figure(folder: Path, data: dict) -> Path | None:
    """Reference path and actual tool path in the path frame, the deviation coloured."""
    cases = [c for c in _CASES if data[c] and np.isfinite(data[c].get("D_mm", [np.nan])).any()]
    if not cases:
        return None
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 5.5), squeeze=False)
    for ax, case in zip(axes[0], cases, strict=True):
        cols = data[case]
        ax.plot(cols["x_m"] * 1000, cols["y_m"] * 1000, color="0.6", lw=1.0, label="reference")
        D = np.nan_to_num(cols["D_mm"], nan=0.0)
        top = max(float(np.percentile(D, 99)), 0.05)
        sc = ax.scatter(
            cols["x_act_m"] * 1000,
            cols["y_act_m"] * 1000,
            c=np.clip(D, 0, top),
            s=2,
            cmap="viridis",
            vmin=0.0,
            vmax=top,
            label="actual TCP",
        )
        fig.colorbar(sc, ax=ax, label="D [mm] (clipped at its 99th percentile)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [mm] (path frame)")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"{case}: tool path coloured by its deviation")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    return save_figure(fig, folder / "report_path.png")


def _deviation_figure(folder: Path, data: dict, events: dict) -> Path | None:
    cases = [c for c in _CASES if data[c] and np.isfinite(data[c].get("D_mm", [np.nan])).any()]
    if not cases:
        return None
    fig, axes = plt.subplots(len(cases), 1, figsize=(10, 3.2 * len(cases)), squeeze=False)
    for ax, case in zip(axes[:, 0], cases, strict=True):
        cols = data[case]
        ax.plot(cols["s_m"] * 1000, cols["D_mm"], lw=1.0)
        ax.set_yscale("symlog", linthresh=0.1)
        ax.set_xlabel("arc length along the path [mm]")
        ax.set_ylabel("D [mm]")
        ax.set_title(f"{case}: deviation along the path")
        ax.grid(alpha=0.3, which="both")
        # events at their arc length
        t, s = cols["t_s"], cols["s_m"]
        for e in events.get(case, []):
            if e["kind"] != "jump":
                ax.axvline(
                    float(np.interp(e["time_s"], t, s)) * 1000, color="tab:red", lw=0.6, ls="--"
                )
    return save_figure(fig, folder / "report_deviation.png")


def _joints_figure(folder: Path, data: dict, events: dict, limits) -> Path | None:
    cols = data["system"] or data["held"]
    if not cols:
        return None
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, ax in enumerate(axes.flat, start=1):
        for case, style in (("held", ":"), ("system", "-")):
            c = data[case]
            if c:
                ax.plot(c["t_s"], np.degrees(c[f"q{i}_rad"]), ls=style, lw=1.0, label=case)
        if limits is not None:
            for v in (limits[0][i - 1], limits[1][i - 1]):
                ax.axhline(np.degrees(v), color="tab:red", lw=0.8)
        ax.set_ylabel(f"q{i} [deg]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("Joint references and their limits (red)")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return save_figure(fig, folder / "report_joints.png")


def _divergence_figure(folder: Path, data: dict, events: dict) -> Path | None:
    """Robot against twin in lockstep: the largest joint difference and the TCP distance."""
    cols = data["system"]
    if not cols or not np.isfinite(cols.get("div_rad", [np.nan])).any():
        return None
    fig, (axq, axt) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    axq.plot(cols["t_s"], np.degrees(cols["div_rad"]), lw=1.0)
    axq.set_ylabel("largest joint difference [deg]")
    axq.set_title("Robot against twin (lockstep)")
    axt.plot(cols["t_s"], cols["div_tcp_mm"], lw=1.0, color="tab:orange")
    axt.set_ylabel("TCP distance [mm]")
    axt.set_xlabel("time [s]")
    for ax in (axq, axt):
        ax.grid(alpha=0.3)
        _mark_events(ax, events.get("system", []))
    return save_figure(fig, folder / "report_divergence.png")


def _embed(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(path.name)}">'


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
    data = {
        c: (_read_csv(folder / f"{c}.csv") if (folder / f"{c}.csv").is_file() else {})
        for c in _CASES
    }
    events = _events(folder)
    scene = _scene(summary)
    limits = _limits(scene)
    contour_figures = _contour_figures(folder, data, scene, summary)
    figures = contour_figures + [
        f
        for f in (
            _path_figure(folder, data),
            _deviation_figure(folder, data, events),
            _joints_figure(folder, data, events, limits),
            _divergence_figure(folder, data, events),
        )
        if f is not None
    ]
    existing = [folder / n for n in summary.get("figures", []) if (folder / n).is_file()]
    camera = sorted(folder.glob("*_camera_overlay.png"))
    rows = []
    for case in _CASES:
        c = summary.get("cases", {}).get(case)
        if c is None:
            rows.append(
                f"<tr><td>{case}</td><td colspan=7>not run (interrupted before it)</td></tr>"
            )
            continue
        kinds = (
            ", ".join(f"{k} x{len(v)}" for k, v in c.get("events_by_kind", {}).items()) or "none"
        )
        end = "completed" if c.get("completed") else f"stopped at {c.get('stopped_at_s')} s"
        rows.append(
            "<tr>"
            + "".join(
                f"<td>{html.escape(str(v))}</td>"
                for v in (
                    case,
                    end,
                    c.get("D_max_mm", ""),
                    c.get("D_rms_mm", ""),
                    c.get("D_contour_max_mm", ""),
                    c.get("D_contour_rms_mm", ""),
                    c.get("q7_range_m", ""),
                    kinds,
                )
            )
            + "</tr>"
        )
    state = (
        "finished" if summary.get("finished") else "interrupted: the report shows what was logged"
    )
    twin = summary.get("twin", {})
    name = html.escape(str(summary.get("scene_name", "")))
    scene_file = html.escape(str(summary.get("scene", "")))
    mode = html.escape(str(summary.get("mode", "")))
    controller = html.escape(str(twin.get("controller", "none (kinematic run)")))
    header = "".join(
        f"<th>{h}</th>"
        for h in (
            "case",
            "end",
            "D max [mm]",
            "D rms [mm]",
            "D on the contour, max [mm]",
            "D on the contour, rms [mm]",
            "q7 range [m]",
            "events",
        )
    )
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
{"".join(_embed(p) for p in figures + existing)}
</body></html>
"""
    out = folder / "report.html"
    out.write_text(page, encoding="utf-8")
    return out
