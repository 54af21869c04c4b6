"""Every figure of a run folder, drawn once, from its CSV files (so they work on an
interrupted run too). The run's figures (:func:`plot_run`): the joints without and with
q7 (the paper's Figure 7), q7 with the indicators against their thresholds, and for
dynamic runs D (the paper's Figure 8), the actual joints and the drives. The report's
(:func:`report_figures`): each part with the tool on its contour, the path coloured by D,
D along the arc length, the joints with their limits, the lockstep's divergence."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.report.data import (
    CASES,
    mark_events,
    outline_path_frame,
    plt,
    q7_arrive,
    read_case_csvs,
    read_events,
    save_figure,
    seen_outline,
)

__all__ = ["plot_run", "report_figures"]


def plot_run(folder: Path, thresholds: tuple[float, float, float, float]) -> list[Path]:
    """Write the figures of the run in ``folder``; returns their paths."""
    folder = Path(folder)
    events = read_events(folder)
    data = read_case_csvs(folder)
    written = []

    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    titles = {"held": "q7 held at its start (baseline)", "system": "q7 moved by the system"}
    for ax, case in zip(axes, ("held", "system"), strict=True):
        cols = data[case]
        if cols:
            for i in range(1, 7):
                ax.plot(cols["t_s"], np.degrees(cols[f"q{i}_rad"]), lw=1.0, label=f"q{i}")
            mark_events(ax, events.get(case, []))
        ax.set_title(f"Joint references, {titles[case]}")
        ax.set_ylabel("angle [deg]")
        ax.set_ylim(-200, 200)
        ax.grid(alpha=0.3)
        if cols:
            ax.legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1].set_xlabel("time [s]")
    written.append(save_figure(fig, folder / "joints.png"))

    cols = data["system"]
    fig, (ax7, axj) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    if cols:
        ax7.plot(cols["t_s"], cols["q7_m"], color="tab:blue", label="q7 measured")
        moving = cols["switch"] > 0.5
        ax7.fill_between(
            cols["t_s"],
            0,
            1,
            where=moving,
            transform=ax7.get_xaxis_transform(),
            color="tab:blue",
            alpha=0.12,
            label="q7 drive on",
        )
        colours = ("tab:red", "tab:purple", "tab:brown", "tab:green")
        for k, (name, colour) in enumerate(zip(("J1", "J2", "J3", "J4"), colours, strict=True)):
            axj.plot(cols["t_s"], cols[name], color=colour, lw=1.0, label=name)
            axj.axhline(thresholds[k], color=colour, lw=0.7, ls=":")
        mark_events(axj, events.get("system", []))
    ax7.set_ylabel("q7 [m]")
    ax7.set_title("Redundant axis and indicators with the system (dotted: thresholds)")
    ax7.grid(alpha=0.3)
    axj.set_ylabel("indicator")
    axj.set_ylim(0, 1.05)
    axj.set_xlabel("time [s]")
    axj.grid(alpha=0.3)
    if cols:  # (a run that ended before its system case has nothing to name)
        ax7.legend(loc="upper right", fontsize=8)
        axj.legend(loc="upper right", fontsize=8, ncol=5)
    written.append(save_figure(fig, folder / "q7_indicators.png"))
    if any(np.isfinite(data[c].get("U1_V", np.array([np.nan]))).any() for c in data if data[c]):
        written += _plot_twin(folder, data, events)
    return written


def _plot_twin(folder: Path, data: dict, events: dict) -> list[Path]:
    """The dynamic run's figures: D (the paper's Figure 8), actual joints beside their
    references, drive voltages and currents."""
    written = []
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    names = {"held": "D1, q7 held", "system": "D2, with the system"}
    for ax, case in zip(axes, ("held", "system"), strict=True):
        cols = data[case]
        if cols:
            ax.plot(cols["t_s"], cols["D_mm"], lw=1.0, color="tab:blue")
            ax.set_yscale("symlog", linthresh=0.1)
            mark_events(ax, events.get(case, []))
            peak = np.nanmax(cols["D_mm"]) if np.isfinite(cols["D_mm"]).any() else np.nan
            ax.set_title(f"Deviation of the TCP from the path, {names[case]} (max {peak:.3g} mm)")
        ax.set_ylabel("D [mm]")
        ax.grid(alpha=0.3, which="both")
    axes[-1].set_xlabel("time [s]")
    written.append(save_figure(fig, folder / "deviation.png"))

    cols = data["system"]
    if cols:
        fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
        for i, ax in enumerate(axes.flat, start=1):
            ax.plot(cols["t_s"], np.degrees(cols[f"q{i}_rad"]), lw=1.0, label="reference")
            ax.plot(cols["t_s"], np.degrees(cols[f"q{i}_act_rad"]), lw=0.8, ls="--", label="actual")
            ax.set_ylabel(f"q{i} [deg]")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=8)
        axes[0, 0].set_title("Joints with the system: reference and actual")
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        written.append(save_figure(fig, folder / "joints_actual.png"))

        fig, (axu, axi) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for i in range(1, 8):
            axu.plot(cols["t_s"], cols[f"U{i}_V"], lw=0.7, label=f"U{i}")
            axi.plot(cols["t_s"], cols[f"I{i}_A"], lw=0.7, label=f"I{i}")
        axu.set_title("Drive voltages and currents with the system (7: the redundant axis)")
        axu.set_ylabel("voltage [V]")
        axi.set_ylabel("current [A]")
        axi.set_xlabel("time [s]")
        for ax in (axu, axi):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, ncol=7, loc="upper right")
        written.append(save_figure(fig, folder / "drives.png"))
    return written


def _contour_figures(folder: Path, data: dict, scene, summary: dict) -> list[Path]:
    """Per part: its outline, the reference contour and the actual tool along it with the
    deviation magnified and coloured (left), and D along the contour's arc length for
    both cases, with the system's D_part (the tool against the part's true edge) where
    it is known (right)."""
    parts = set()
    for case in CASES:
        cols = data[case]
        if cols and "contour_part" in cols and "D_mm" in cols:
            parts |= {int(v) for v in cols["contour_part"] if np.isfinite(v) and v > 0}
    out = []
    for n in sorted(parts):
        fig, (axp, axd) = plt.subplots(1, 2, figsize=(13, 5.2))
        outline, label = seen_outline(summary, n), "part (as the camera saw it)"
        if outline is None:
            outline, label = outline_path_frame(scene, n - 1, q7_arrive(summary, n)), "part"
        if outline is not None:
            axp.fill(outline[:, 0] * 1000, outline[:, 1] * 1000, color="0.88", label=label)
        D_all = []
        for case in CASES:
            cols = data[case]
            if not cols or "contour_part" not in cols:
                continue
            on = cols["contour_part"] == n
            if on.any():
                D_all.append(np.nan_to_num(cols["D_mm"][on]))
        top = max([float(np.max(d)) for d in D_all if len(d)] + [0.05])
        drawn = False
        for case, marker in (("system", "o"), ("held", "x")):
            cols = data[case]
            if not cols or "contour_part" not in cols:
                continue
            on = cols["contour_part"] == n
            if not on.any():
                continue
            sc = _case_on_contour(axp, axd, cols, on, case, marker, top, first=not drawn)
            drawn = True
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
        axd.set_ylabel("distance [mm]")
        axd.set_yscale("symlog", linthresh=0.1)
        axd.set_title(f"part {n}: deviation along the contour")
        axd.legend(fontsize=8)
        axd.grid(alpha=0.3, which="both")
        out.append(save_figure(fig, folder / f"report_contour_part{n}.png"))
    return out


def _case_on_contour(axp, axd, cols: dict, on, case: str, marker: str, top: float, first: bool):
    """One case on a part's contour: its actual tool with the deviation magnified so that
    its 99th percentile shows as 4 % of the part's size, coloured by D up to ``top`` [mm]
    (``axp``; the reference contour too where ``first``), and D along the arc length,
    with the system's D_part (``axd``). The scatter, for the colour bar."""
    rx, ry = cols["x_m"][on] * 1000, cols["y_m"][on] * 1000
    ax_, ay_ = cols["x_act_m"][on] * 1000, cols["y_act_m"][on] * 1000
    D = np.nan_to_num(cols["D_mm"][on])
    size = max(np.ptp(rx), np.ptp(ry), 1.0)
    gain = 0.04 * size / max(float(np.percentile(D, 99)), 0.01)
    if first:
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
    axd.plot((s - s[0]) * 1000, D, lw=1.0, label=f"{case}: D (the tool against its path)")
    if case == "system" and "D_part_mm" in cols and np.isfinite(cols["D_part_mm"][on]).any():
        axd.plot(
            (s - s[0]) * 1000,
            cols["D_part_mm"][on],
            lw=1.0,
            color="tab:red",
            label="system: D_part (the tool against the part's true edge)",
        )
    return sc


def _path_figure(folder: Path, data: dict) -> Path | None:
    """Reference path and actual tool path in the path frame, the deviation coloured."""
    cases = [c for c in CASES if data[c] and np.isfinite(data[c].get("D_mm", [np.nan])).any()]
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
    cases = [c for c in CASES if data[c] and np.isfinite(data[c].get("D_mm", [np.nan])).any()]
    if not cases:
        return None
    fig, axes = plt.subplots(len(cases), 1, figsize=(10, 3.2 * len(cases)), squeeze=False)
    for ax, case in zip(axes[:, 0], cases, strict=True):
        cols = data[case]
        ax.plot(cols["s_m"] * 1000, cols["D_mm"], lw=1.0, label="the twin's tool")
        D_robot = cols.get("D_robot_mm")
        if D_robot is not None and np.isfinite(D_robot).any():
            ax.plot(cols["s_m"] * 1000, D_robot, lw=0.8, label="the robot's (its own feedback)")
            ax.legend(fontsize=8)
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
        mark_events(ax, events.get("system", []))
    return save_figure(fig, folder / "report_divergence.png")


def report_figures(folder: Path, data: dict, events: dict, scene, summary: dict) -> list[Path]:
    """The report's figures (each part's first); returns the paths of those drawn."""
    limits = None
    if scene is not None:
        limits = list(scene.limits.lower[:6]), list(scene.limits.upper[:6])
    drawn = [
        _path_figure(folder, data),
        _deviation_figure(folder, data, events),
        _joints_figure(folder, data, events, limits),
        _divergence_figure(folder, data, events),
    ]
    return _contour_figures(folder, data, scene, summary) + [f for f in drawn if f is not None]
