"""The parts log's page (``parts.html``): per part name, the pass rate, the profile
deviation run after run as a control chart (the tolerance's zone drawn, each part that
failed marked) and the tool against the drawing beside it; then every row."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

__all__ = ["parts_page", "parts_table"]

_TABLE = (
    ("time_utc", "time (UTC)"),
    ("run", "run"),
    ("case_name", "case"),
    ("part_no", "#"),
    ("part", "part"),
    ("verdict", "verdict"),
    ("profile_max_mm", "profile max [mm]"),
    ("profile_rms_mm", "rms [mm]"),
    ("tolerance_mm", "tolerance [mm]"),
    ("residual_mm", "fit residual [mm]"),
    ("holes_seen", "holes found"),
    ("holes_worst_mm", "holes worst [mm]"),
    ("D_drawing_max_mm", "D_drawing max [mm]"),
    ("D_drawing_from", "from"),
    ("D_part_max_mm", "D_part max [mm]"),
    ("path_from", "path from"),
    ("findings", "out of tolerance"),
)


def _value(row: dict, key: str) -> object:
    """A row's value for the table (``holes_seen``: found of the drawing's, "2/2")."""
    if key == "holes_seen":
        n = row.get("holes")
        return None if n is None else f"{row.get('holes_found') or 0}/{n}"
    if key == "findings":
        return row.get("findings") or None
    return row.get(key)


def _cell(v: object) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def parts_table(rows: list[dict]) -> str:
    """The rows as a plain text table (time shortened to the second)."""
    head = [label for _, label in _TABLE]
    body = [
        [_cell(_value(r, k))[:19] if k == "time_utc" else _cell(_value(r, k)) for k, _ in _TABLE]
        for r in rows
    ]
    widths = [
        max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)
    ]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines)


def _chart(name: str, rows: list[dict]) -> str:
    """One part name's control chart as an embedded PNG: the parts in the order they were
    done (the first's and last's times under the axis)."""
    n = np.arange(1, len(rows) + 1)
    prof = np.array([r["profile_max_mm"] for r in rows], dtype=float)
    half = np.array([r["tolerance_mm"] / 2.0 for r in rows], dtype=float)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True, constrained_layout=True)
    edges = np.concatenate([[0.5], n + 0.5])
    ax.stairs(half, edges, baseline=-half, fill=True, color="#dff0d8", label="tolerance zone")
    ax.plot(n, prof, "o-", color="#1f77b4", ms=4, lw=1, label="profile deviation, worst")
    bad = [r["verdict"] != "pass" for r in rows]
    if any(bad):
        ax.plot(n[bad], prof[bad], "x", color="#d62728", ms=9, mew=2, label="out: part_mismatch")
    ax.plot(n, [r["profile_rms_mm"] for r in rows], ".", color="#7f7f7f", label="rms")
    ax.axhline(0.0, color="k", lw=0.5)
    lim = 1.15 * max(float(np.max(np.abs(prof))), float(np.max(half)))
    ax.set_ylim(-lim, lim)
    ax.set_ylabel("deviation [mm]\n(+: outside the drawing)")
    ax.set_title(f"{name}: the seen part against its drawing")
    ax.legend(loc="upper left", fontsize=8)
    shown = False
    for source, colour in (("robot", "#2ca02c"), ("twin", "#ff7f0e")):
        k = [i for i, r in enumerate(rows) if r["D_drawing_from"] == source]
        if k:
            v = [rows[i]["D_drawing_max_mm"] for i in k]
            bx.plot(
                n[k], v, "o-", color=colour, ms=4, lw=1, label=f"D_drawing max, the {source}'s tool"
            )
            shown = True
    k = [i for i, r in enumerate(rows) if r["D_part_max_mm"] is not None]
    if k:
        v = [rows[i]["D_part_max_mm"] for i in k]
        bx.plot(
            n[k],
            v,
            "s",
            mfc="none",
            color="#9467bd",
            ms=6,
            label="D_part max (twin: the true edge)",
        )
        shown = True
    tops = [r[k] for r in rows for k in ("D_drawing_max_mm", "D_part_max_mm") if r[k] is not None]
    bx.set_ylim(0.0, 1.25 * max(tops) if tops else 1.0)
    bx.set_ylabel("tool against it [mm]")
    first, last = rows[0]["time_utc"][:16], rows[-1]["time_utc"][:16]
    bx.set_xlabel(f"parts in the order done ({first} to {last} UTC)")
    bx.set_xlim(0.5, len(rows) + 0.5)
    if len(rows) <= 20:
        bx.set_xticks(n)
    else:
        bx.xaxis.set_major_locator(MaxNLocator(integer=True))
    if shown:
        bx.legend(loc="lower left", fontsize=8)
    else:
        bx.text(
            0.5,
            0.5,
            "no contour run (kinematic runs, or parts left)",
            ha="center",
            va="center",
            transform=bx.transAxes,
            color="#7f7f7f",
        )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(name)}">'


def parts_page(rows: list[dict], out: Path, source: Path) -> Path:
    """Write ``out`` (parts.html) for ``rows`` of the parts log at ``source``."""
    names = sorted({r["part"] for r in rows})
    sections = []
    summary_rows = []
    for name in names:
        mine = [r for r in rows if r["part"] == name]
        passed = sum(r["verdict"] == "pass" for r in mine)
        files = sorted({r["drawing_file"] for r in mine})
        summary_rows.append(
            f"<tr><td>{html.escape(name)}</td><td>{html.escape(', '.join(files))}</td>"
            f"<td>{len(mine)}</td><td>{passed}</td><td>{100.0 * passed / len(mine):.0f} %</td>"
            f"<td>{max(abs(r['profile_max_mm']) for r in mine):.3f}</td></tr>"
        )
        sections.append(f"<h2>{html.escape(name)}</h2>\n{_chart(name, mine)}")
    head = "".join(f"<th>{html.escape(label)}</th>" for _, label in _TABLE)
    body = "\n".join(
        "<tr"
        + (' class="fail"' if r["verdict"] != "pass" else "")
        + ">"
        + "".join(f"<td>{html.escape(_cell(_value(r, k)))}</td>" for k, _ in _TABLE)
        + "</tr>"
        for r in rows
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>twincell parts log</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; color: #222; }}
table {{ border-collapse: collapse; font-size: 0.85em; margin-bottom: 1.5em; }}
td, th {{ border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }}
th {{ background: #f3f3f3; }}
tr.fail td {{ background: #fbe3e4; }}
img {{ max-width: 100%; }}
</style></head><body>
<h1>Parts log</h1>
<p>{len(rows)} parts from {html.escape(str(source))}: each seen part registered to its
drawing, its profile deviation (signed, + where the part is outside its drawing) against
its profile tolerance, and the tool against the drawing placed where the camera saw the
part (D_drawing: from the robot's own feedback in hardware runs, the twin's tool
otherwise).</p>
<table><tr><th>part</th><th>drawing</th><th>inspected</th><th>passed</th><th>pass rate</th>
<th>worst |profile| [mm]</th></tr>
{"".join(summary_rows)}
</table>
{"".join(sections)}
<h2>Every part</h2>
<table><tr>{head}</tr>
{body}
</table>
</body></html>
"""
    out.write_text(page, encoding="utf-8")
    return out
