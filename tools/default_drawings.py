"""Draws the default job's parts' drawings (scenes/parts/cover.dxf, lplate.dxf) with
ezdxf: the cover plate's four sides and its four 9.29 mm corners as LINEs and true ARCs,
the L plate's outline as one closed LWPOLYLINE. Their part files are imported from them:

    .venv/bin/python tools/default_drawings.py
    twincell part import scenes/parts/cover.dxf --thickness-mm 6 --mass-kg 0.3 \
        --colour 0.85 0.55 0.15 1 -o scenes/parts/cover.toml
    twincell part import scenes/parts/lplate.dxf --thickness-mm 8 --mass-kg 0.15 \
        --colour 0.2 0.6 0.9 1 -o scenes/parts/lplate.toml
"""

from __future__ import annotations

from pathlib import Path

import ezdxf
from ezdxf import units

PARTS = Path(__file__).resolve().parents[1] / "scenes" / "parts"

# the cover (ours, from the default job's layout design): 117.14 x 115.02 mm, corners r 9.29
HALF_X_MM, HALF_Y_MM, CORNER_MM = 58.57, 57.51, 9.29


def cover(path: Path) -> None:
    doc = ezdxf.new("R2010", units=units.MM)
    doc.layers.add("OUTLINE")
    msp = doc.modelspace()
    a, b, r = HALF_X_MM, HALF_Y_MM, CORNER_MM
    at = {"layer": "OUTLINE"}
    msp.add_line((-(a - r), -b), (a - r, -b), dxfattribs=at)
    msp.add_line((a, -(b - r)), (a, b - r), dxfattribs=at)
    msp.add_line((a - r, b), (-(a - r), b), dxfattribs=at)
    msp.add_line((-a, b - r), (-a, -(b - r)), dxfattribs=at)
    msp.add_arc((a - r, -(b - r)), r, 270.0, 360.0, dxfattribs=at)
    msp.add_arc((a - r, b - r), r, 0.0, 90.0, dxfattribs=at)
    msp.add_arc((-(a - r), b - r), r, 90.0, 180.0, dxfattribs=at)
    msp.add_arc((-(a - r), -(b - r)), r, 180.0, 270.0, dxfattribs=at)
    doc.saveas(path)


def lplate(path: Path) -> None:
    doc = ezdxf.new("R2010", units=units.MM)
    doc.layers.add("OUTLINE")
    msp = doc.modelspace()
    corners = [(-50, -45), (50, -45), (50, -5), (-10, -5), (-10, 45), (-50, 45)]
    msp.add_lwpolyline(corners, close=True, dxfattribs={"layer": "OUTLINE"})
    doc.saveas(path)


if __name__ == "__main__":
    cover(PARTS / "cover.dxf")
    lplate(PARTS / "lplate.dxf")
    print(f"{PARTS / 'cover.dxf'}, {PARTS / 'lplate.dxf'}")
