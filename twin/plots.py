"""Figures of a run folder, read back from its CSV files (so they work on an interrupted
run too): the joints without and with q7 (the paper's Figure 7), and q7 with the
indicators against their thresholds."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_run", "save_figure"]

_EVENT_COLOURS = {
    "joint_limit": "tab:red",
    "jump": "tab:orange",
    "shoulder_singularity": "tab:purple",
    "wrist_singularity": "tab:brown",
    "boundary": "black",
    "safe_stop": "tab:pink",
}


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write (110 dpi) and close a figure; returns its path."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        return {}
    header, data = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = []
        for row in data:
            try:
                vals.append(float(row[j]))
            except (ValueError, IndexError):
                vals.append(np.nan)
        cols[name] = np.asarray(vals)
    return cols


def _events(folder: Path) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    path = folder / "events.jsonl"
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                e = json.loads(line)
                out.setdefault(e["case"], []).append(e)
    return out


def _mark_events(ax: plt.Axes, events: list[dict]) -> None:
    seen: set[str] = set()
    for e in events:
        if e["kind"] == "jump":
            continue  # jumps are visible in the curves themselves
        label = e["kind"] if e["kind"] not in seen else None
        seen.add(e["kind"])
        ax.axvline(e["time_s"], color=_EVENT_COLOURS[e["kind"]], lw=0.8, ls="--", label=label)


def plot_run(folder: Path, thresholds: tuple[float, float, float, float]) -> list[Path]:
    """Write the figures of the run in ``folder``; returns their paths."""
    folder = Path(folder)
    events = _events(folder)
    data = {
        c: _read_csv(folder / f"{c}.csv") if (folder / f"{c}.csv").is_file() else {}
        for c in ("held", "system")
    }
    written = []

    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    titles = {"held": "q7 held at its start (baseline)", "system": "q7 moved by the system"}
    for ax, case in zip(axes, ("held", "system"), strict=True):
        cols = data[case]
        if cols:
            for i in range(1, 7):
                ax.plot(cols["t_s"], np.degrees(cols[f"q{i}_rad"]), lw=1.0, label=f"q{i}")
            _mark_events(ax, events.get(case, []))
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
        _mark_events(axj, events.get("system", []))
    ax7.set_ylabel("q7 [m]")
    ax7.set_title("Redundant axis and indicators with the system (dotted: thresholds)")
    ax7.grid(alpha=0.3)
    ax7.legend(loc="upper right", fontsize=8)
    axj.set_ylabel("indicator")
    axj.set_ylim(0, 1.05)
    axj.set_xlabel("time [s]")
    axj.grid(alpha=0.3)
    axj.legend(loc="upper right", fontsize=8, ncol=5)
    fig.tight_layout()
    path = folder / "q7_indicators.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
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
            _mark_events(ax, events.get(case, []))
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
