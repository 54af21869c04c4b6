"""Reading a run folder back for its figures and its report: the CSV columns, the events,
the run's scene (when its file is still there), and the figure helpers they share."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

from twin.runfolder.layout import CASES, case_rows

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from control.errors import TwincellError  # noqa: E402

__all__ = [
    "CASES",
    "mark_events",
    "outline_path_frame",
    "q7_arrive",
    "read_case_csvs",
    "read_csv",
    "read_events",
    "scene_of_run",
    "save_figure",
]


_EVENT_COLOURS = {
    "joint_limit": "tab:red",
    "jump": "tab:orange",
    "shoulder_singularity": "tab:purple",
    "wrist_singularity": "tab:brown",
    "boundary": "black",
    "safe_stop": "tab:pink",
    # what a real camera saw
    "part_arrived": "tab:green",
    "two_parts": "tab:olive",
    "part_left_unworked": "tab:cyan",
    "part_unreachable": "tab:gray",
    # what the vision could not resolve (a gap closed, a tab left out)
    "narrow_feature": "gold",
}


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write (110 dpi) and close a figure; returns its path."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """A case's CSV by column (a cell missing or not a number: NaN; a last row cut short
    by a killed run left out)."""
    rows = case_rows(path)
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


def read_events(folder: Path) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    path = folder / "events.jsonl"
    if path.is_file():
        text = path.read_text(encoding="utf-8")
        whole = text[: text.rfind("\n") + 1]  # (a last line a kill cut short: left out)
        for line in whole.splitlines():
            if line.strip():
                e = json.loads(line)
                out.setdefault(e["case"], []).append(e)
    return out


def mark_events(ax: plt.Axes, events: list[dict]) -> None:
    seen: set[str] = set()
    for e in events:
        if e["kind"] == "jump":
            continue  # jumps are visible in the curves themselves
        label = e["kind"] if e["kind"] not in seen else None
        seen.add(e["kind"])
        colour = _EVENT_COLOURS.get(e["kind"], "0.4")  # a kind added later: grey
        ax.axvline(e["time_s"], color=colour, lw=0.8, ls="--", label=label)


def read_case_csvs(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    """Each case's columns (empty for a case that has no CSV)."""
    return {
        c: read_csv(folder / f"{c}.csv") if (folder / f"{c}.csv").is_file() else {} for c in CASES
    }


def scene_of_run(summary: dict):
    """The run's scene, when its file is still there (else None)."""
    from twin.files.scene import load_scene

    try:
        return load_scene(Path(summary["scene"]))
    except (KeyError, OSError, TwincellError):
        return None


def outline_path_frame(scene, index: int, q7_arrive_m: float) -> np.ndarray | None:
    """Part ``index``'s outline in the path frame [m], closed; on a conveyor it arrived
    at its place with the belt at ``q7_arrive_m``."""
    if scene is None or index >= len(scene.parts):
        return None
    placed = scene.parts[index]
    ring = np.asarray(placed.part.polygon.exterior.coords)
    c, s = np.cos(placed.yaw_rad), np.sin(placed.yaw_rad)
    xy = ring @ np.array([[c, s], [-s, c]]) + np.asarray(placed.position_m[:2])
    base = np.column_stack([xy, np.full(len(xy), placed.position_m[2])])
    axis = scene.axis
    return axis.to_path(base, q7_arrive_m if axis.kind == "conveyor" else 0.0)


def seen_outline(summary: dict, part: int) -> np.ndarray | None:
    """Part ``part`` (from 1) as a real camera saw it: its outline in the path frame [m]
    (None: a part the scene put there)."""
    for case in ("system", "planned", "held"):
        for cap in summary.get("cases", {}).get(case, {}).get("captures", []):
            if cap.get("part") == part and cap.get("seen"):
                return np.asarray(cap["seen"]["outline_path_m"], dtype=float)
    return None


def q7_arrive(summary: dict, part: int) -> float:
    """The belt's q7 when part ``part`` (from 1) arrived, from the run's captures."""
    for case in ("system", "planned", "held"):
        for cap in summary.get("cases", {}).get(case, {}).get("captures", []):
            if cap.get("part") == part:
                return float(cap.get("q7_arrive_m", 0.0))
    return 0.0
