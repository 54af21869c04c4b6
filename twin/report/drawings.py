"""The report's parts against their drawings: per case and part the verdict, the pose
the seen part was registered at, the profile deviation (worst, rms, where) and the tool
against the drawing (D_drawing: what a real cell measures, from the twin's tool and the
robot's own feedback) beside the tool against the true edge (D_part, the twin's alone);
and the profile along each drawing, with its tolerance zone, as a figure."""

from __future__ import annotations

import html
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["drawings_section", "profile_figures"]

_COLUMNS = (
    "case",
    "part",
    "drawing",
    "verdict",
    "pose x, y [mm], yaw [deg]",
    "fit residual [mm]",
    "profile worst / rms [mm]",
    "where (along the drawing)",
    "holes",
    "tolerance [mm]",
    "path from",
    "D_part max [mm]",
    "D_drawing max, twin / robot [mm]",
)


def _mm(x: object, digits: int = 3) -> str:
    return "-" if x is None else f"{float(x):.{digits}f}"


def _rows(summary: dict) -> list[tuple[str, dict, dict]]:
    out = []
    for case in summary.get("run_cases") or ["held", "system"]:
        c = summary.get("cases", {}).get(case)
        if not isinstance(c, dict):
            continue
        for cap in c.get("captures", []):
            if cap.get("inspection"):
                contour = next((x for x in c.get("contours", []) if x["part"] == cap["part"]), {})
                out.append((case, cap, contour))
    return out


def _holes_cell(ins: dict) -> str:
    """The holes' cell: in a few words, and each hole out of tolerance (or not in the
    drawing) on a line of its own."""
    if "holes_in_words" not in ins:  # (a run folder from before holes were inspected)
        return "-"
    lines = [ins["holes_in_words"]]
    lines += [f for f in ins.get("findings", []) if "hole" in f]
    return "<br>".join(html.escape(x) for x in lines)


def drawings_section(summary: dict, figures: list[Path]) -> str:
    """The section's HTML ("" where no part had a drawing); ``figures``: the profile
    figures to embed (:func:`profile_figures`), with ``embed`` done by the caller."""
    rows = _rows(summary)
    if not rows:
        return ""
    body = []
    for case, cap, contour in rows:
        ins = cap["inspection"]
        pose = ins["pose"]
        ok = ins["verdict"] == "pass"
        cells = (
            case,
            f"{cap['part']} ({cap.get('part_name', '')})",
            ins["drawing"]["file"],
            f'<b class="{"pass" if ok else "fail"}">{"in tolerance" if ok else "MISMATCH"}</b>',
            f"{pose['x_mm']:.2f}, {pose['y_mm']:.2f}, {pose['yaw_deg']:.2f}",
            _mm(ins["residual_mm"]),
            f"{ins['profile_max_mm']:+.3f} / {ins['profile_rms_mm']:.3f}",
            html.escape(f"{ins['at_s_mm']:.1f} mm, {ins['at_entity']}"),
            _holes_cell(ins),
            f"{ins['tolerance_mm']:g} ({ins['mode']})",
            cap.get("path_from", "image"),
            _mm(contour.get("D_part_max_mm")),
            f"{_mm(contour.get('D_drawing_max_mm'))} / "
            f"{_mm(contour.get('D_drawing_robot_max_mm'))}",
        )
        body.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    head = "".join(f"<th>{html.escape(h)}</th>" for h in _COLUMNS)
    return (
        "<h2>The parts against their drawings</h2>"
        "<p>Each seen part registered to its drawing (rigid, in the belt's plane), its "
        "profile deviation along the drawing (+: the part outside it) judged against the "
        "profile tolerance (the zone's width), and the tool against the drawing placed "
        "where the camera saw the part (D_drawing: what a real cell measures, from the "
        "robot's own feedback) beside the tool against the part's true edge (D_part: only "
        "the twin knows it). A part out of tolerance is flagged part_mismatch and, unless "
        'it says on_mismatch = "run", left.</p>'
        f'<table id="drawings"><tr>{head}</tr>{"".join(body)}</table>'
    )


def _read_profile(path: Path) -> dict[str, np.ndarray]:
    """A ``*_profile.csv``'s columns (its first line, a comment, skipped)."""
    with open(path, encoding="utf-8") as f:
        lines = [ln.strip().split(",") for ln in f if ln.strip() and not ln.startswith("#")]
    head, rows = lines[0], lines[1:]
    cols = {h: [r[k] for r in rows] for k, h in enumerate(head)}
    return {
        "s_mm": np.array(cols["s_mm"], dtype=float),
        "deviation_mm": np.array(cols["deviation_mm"], dtype=float),
        "of": np.array(cols["of"]),
        # (a file from before holes were inspected: the outline's alone)
        "loop": np.array(cols.get("loop", ["outline"] * len(rows))),
    }


def profile_figures(folder: Path, summary: dict) -> list[Path]:
    """``report_profile_partN.png``: the lead case's profile of each part along its
    drawing (from ``CASE_partN_profile.csv``), the tolerance zone drawn."""
    lead = summary.get("lead_case") or "system"
    out = []
    for case, cap, _ in _rows(summary):
        if case != lead:
            continue
        n = cap["part"]
        # (one part in the scene: no part tag in the name)
        named = (folder / f"{case}_part{n}_profile.csv", folder / f"{case}_profile.csv")
        csv = next((f for f in named if f.is_file()), None)
        if csv is None:
            continue
        data = _read_profile(csv)
        ins = cap["inspection"]
        holes = [h for h in ins.get("holes", []) if h["found"]]
        fig = _profile_figure(data, ins, holes)
        ax = fig.axes[0]
        ax.set_title(f"part {n} ({cap.get('part_name', '')}) against its drawing, {case} case")
        path = folder / f"report_profile_part{n}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        out.append(path)
    return out


def _profile_figure(data: dict[str, np.ndarray], ins: dict, holes: list[dict]):
    """The outline's profile along the drawing, the tolerance zone and the worst place;
    below it, where the drawing has holes found, each hole's along its own length."""
    half = 0.5 * ins["tolerance_mm"]
    rows = 2 if holes else 1
    fig, axes = plt.subplots(
        rows, 1, figsize=(10, 3.2 * rows), constrained_layout=True, squeeze=False
    )
    ax = axes[0, 0]
    outline = data["loop"] == "outline"
    ax.axhspan(-half, half, color="#dff0d8", label=f"tolerance zone (+-{half:g} mm)")
    for of, style, label in (
        ("drawing", "-", "the drawing against the edge seen"),
        ("seen", ".", "the edge seen against the drawing"),
    ):
        m = outline & (data["of"] == of)
        ax.plot(data["s_mm"][m], data["deviation_mm"][m], style, ms=2, lw=0.8, label=label)
    ax.plot(
        [ins["at_s_mm"]],
        [ins["profile_max_mm"]],
        "o",
        mfc="none",
        color="#d62728",
        ms=9,
        label=f"worst {ins['profile_max_mm']:+.3f} mm",
    )
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel(f"along {ins['drawing']['file']} [mm]")
    ax.set_ylabel("deviation [mm]")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    if holes:
        bx = axes[1, 0]
        bx.axhspan(-half, half, color="#dff0d8")
        for h in holes:
            m = (data["loop"] == f"hole{h['hole']}") & (data["of"] == "drawing")
            off = np.hypot(*h["offset_mm"])
            bx.plot(
                data["s_mm"][m],
                data["deviation_mm"][m],
                "-",
                lw=0.8,
                label=f"hole {h['hole']} ({h['size_mm']:.1f} mm): worst "
                f"{h['profile_max_mm']:+.3f} mm, centre {off:.3f} mm off",
            )
        bx.axhline(0.0, color="k", lw=0.5)
        bx.set_xlabel("along each hole of the drawing, from its first vertex [mm]")
        bx.set_ylabel("deviation [mm]")
        bx.set_title("the holes (+: material over the profile, the hole too small there)")
        bx.legend(loc="upper right", fontsize=8)
    return fig
