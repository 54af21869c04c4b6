"""A part file written from a drawing (``twincell part import``): its outline and holes
as read and flattened, and the ``[drawing]`` it came from, with its hash, so that a part
placed from the file is checked against that drawing (and a changed drawing is noticed)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from drawings import Drawing

__all__ = ["write_part_file"]


def _ring_mm(ring: np.ndarray) -> str:
    rows = [f"  [{x * 1e3:.6f}, {y * 1e3:.6f}]," for x, y in np.asarray(ring)]
    return "[\n" + "\n".join(rows) + "\n]"


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_part_file(
    drawing: Drawing,
    out: Path,
    thickness_m: float,
    name: str | None = None,
    mass_kg: float | None = None,
    colour: tuple[float, float, float, float] | None = None,
) -> Path:
    """Write the part file ``out`` for ``drawing`` (its outline counter-clockwise, holes
    clockwise, in mm), the drawing named relative to it; written whole or not at all."""
    out = Path(out)
    name = name or out.stem
    rel = os.path.relpath(drawing.path.resolve(), out.resolve().parent)
    lo, hi = drawing.outline_m.min(axis=0), drawing.outline_m.max(axis=0)
    size = (hi - lo) * 1e3
    lines = [
        f"# Imported from {drawing.path.name} by twincell part import: its outline and",
        f"# holes flattened within {drawing.chord_m * 1e3:g} mm of its curves.",
        f"# Units {drawing.units} (from {drawing.units_from}), layer {drawing.layer or 'all'}.",
        "# Edit the drawing and import it again rather than this file.",
        f"name = {_quote(name)}",
        f'description = "{size[0]:.1f} x {size[1]:.1f} mm, from its drawing {drawing.path.name}"',
        f"thickness_m = {thickness_m:.6g}",
    ]
    if mass_kg is not None:
        lines.append(f"mass_kg = {mass_kg:.6g}")
    if colour is not None:
        lines.append("colour = [" + ", ".join(f"{c:.4g}" for c in colour) + "]")
    lines.append(f"outline_mm = {_ring_mm(drawing.outline_m)}")
    if drawing.holes_m:
        lines.append("holes_mm = [")
        for h in drawing.holes_m:
            lines.append(_ring_mm(h[::-1]) + ",")  # (written counter-clockwise, as read)
        lines.append("]")
    lines += [
        "",
        "[drawing]",
        f"file = {_quote(rel)}",
        f"sha256 = {_quote(drawing.sha256)}",
        f"units = {_quote(drawing.units)}",
    ]
    if drawing.layer is not None:
        lines.append(f"layer = {_quote(drawing.layer)}")
    tmp = out.with_name(out.name + ".part")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    os.replace(tmp, out)
    return out
