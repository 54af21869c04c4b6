"""Parts' drawings read from DXF (drawings/): DXFs built with ezdxf, each imported within
0.002 mm of its analytic outline (both ways: the flattened outline's vertices on the
curve, and the curve, sampled densely, within the tolerance of the outline), or refused
with a message that names the entities at fault."""

from __future__ import annotations

import math

import ezdxf
import numpy as np
import pytest
from ezdxf import units
from shapely.geometry import LineString, Point

from drawings import DrawingError, read_dxf
from twin.cli import main
from twin.files.part import load_part

TOL_M = 0.002e-3
EPS_M = 2e-8  # the vertices on the curve (measured against its dense polyline)


def _doc(unit: int = units.MM):
    doc = ezdxf.new("R2010", units=unit)
    return doc, doc.modelspace()


def _off_curve(points_m: np.ndarray, curve_m: np.ndarray) -> tuple[float, float]:
    """How far the flattened ring's vertices lie from the dense analytic curve, and how far
    the curve strays from the ring [m]."""
    ring = LineString(np.vstack([points_m, points_m[:1]]))
    dense = LineString(np.vstack([curve_m, curve_m[:1]]))
    stray = max(ring.distance(Point(p)) for p in curve_m)
    on = max(dense.distance(Point(p)) for p in points_m)
    return on, stray


def _rounded_rect(a: float, b: float, r: float, n: int = 4000) -> np.ndarray:
    """A rounded rectangle's boundary (half sizes a, b, corner radius r), densely [units]."""
    pts = []
    for cx, cy, start in (
        (a - r, -(b - r), -90),
        (a - r, b - r, 0),
        (-(a - r), b - r, 90),
        (-(a - r), -(b - r), 180),
    ):
        t = np.radians(start + np.linspace(0.0, 90.0, n // 4))
        pts.append(np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)]))
    return np.vstack(pts)


def _bulged_rect(msp, a: float, b: float, r: float, **kw) -> None:
    bulge = math.tan(math.pi / 8)  # a quarter turn
    msp.add_lwpolyline(
        [
            (a - r, -b, bulge),
            (a, -b + r, 0),
            (a, b - r, bulge),
            (a - r, b, 0),
            (-a + r, b, bulge),
            (-a, b - r, 0),
            (-a, -b + r, bulge),
            (-a + r, -b, 0),
        ],
        format="xyb",
        close=True,
        **kw,
    )


def test_a_bulged_polyline_with_a_circular_hole(tmp_path):
    doc, msp = _doc()
    _bulged_rect(msp, 60.0, 40.0, 9.0)
    msp.add_circle((12.0, -5.0), 6.5)
    doc.saveas(tmp_path / "plate.dxf")
    d = read_dxf(tmp_path / "plate.dxf")
    on, stray = _off_curve(d.outline_m, _rounded_rect(60.0, 40.0, 9.0) * 1e-3)
    assert on < EPS_M and stray <= TOL_M
    assert d.units == "mm" and d.units_from == "$INSUNITS" and len(d.holes_m) == 1
    t = np.linspace(0.0, 2 * np.pi, 4000, endpoint=False)
    circle = np.column_stack([12.0 + 6.5 * np.cos(t), -5.0 + 6.5 * np.sin(t)]) * 1e-3
    on, stray = _off_curve(d.holes_m[0], circle)
    assert on < EPS_M and stray <= TOL_M
    # the outline counter-clockwise, the hole clockwise (as part files have them)
    x, y = d.outline_m.T
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    x, y = d.holes_m[0].T
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0


def test_lines_and_arcs_an_old_style_polyline_and_an_ellipse_hole(tmp_path):
    doc, msp = _doc()
    # a stadium: two LINEs, two ARCs, end to end but drawn in no order and either way
    msp.add_arc((40.0, 0.0), 15.0, -90.0, 90.0)
    msp.add_line((-40.0, 15.0), (40.0, 15.0))
    msp.add_line((-40.0, -15.0), (40.0, -15.0))
    msp.add_arc((-40.0, 0.0), 15.0, 90.0, 270.0)
    # holes: a POLYLINE (2D, bulged: a round-ended slot) and an ELLIPSE
    pl = msp.add_polyline2d([(-30.0, -4.0), (-20.0, -4.0), (-20.0, 4.0), (-30.0, 4.0)], close=True)
    for v, bulge in zip(pl.vertices, (0.0, 1.0, 0.0, 1.0), strict=True):
        v.dxf.bulge = bulge
    msp.add_ellipse((25.0, 0.0), major_axis=(8.0, 3.0, 0.0), ratio=0.5)
    doc.saveas(tmp_path / "stadium.dxf")
    d = read_dxf(tmp_path / "stadium.dxf")
    t = np.radians(np.linspace(-90.0, 90.0, 2000))
    right = np.column_stack([40.0 + 15.0 * np.cos(t), 15.0 * np.sin(t)])
    left = np.column_stack([-40.0 - 15.0 * np.cos(t), -15.0 * np.sin(t)])
    on, stray = _off_curve(d.outline_m, np.vstack([right, left]) * 1e-3)
    assert on < EPS_M and stray <= TOL_M
    assert len(d.holes_m) == 2
    hole_areas = sorted(
        abs(0.5 * np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1]))
        for h in d.holes_m
    )
    a_major = math.hypot(8.0, 3.0)
    ellipse = math.pi * a_major * 0.5 * a_major * 1e-6
    slot = (10.0 * 8.0 + math.pi * 4.0**2) * 1e-6
    # the chords' area short of the curves' by their perimeter times the tolerance at most
    assert hole_areas == pytest.approx(sorted([ellipse, slot]), abs=60e-3 * TOL_M)
    # the ellipse's points on its curve, and the curve within the tolerance
    e = next(h for h in d.holes_m if h[:, 0].mean() > 0)
    u = np.array([8.0, 3.0]) / a_major
    w = np.array([-u[1], u[0]])
    tt = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    curve = (
        np.array([25.0, 0.0])
        + np.outer(a_major * np.cos(tt), u)
        + np.outer(0.5 * a_major * np.sin(tt), w)
    ) * 1e-3
    on, stray = _off_curve(e, curve)
    assert on < EPS_M and stray <= TOL_M


def test_a_spline_edge(tmp_path):
    doc, msp = _doc()
    fit = [(0.0, 0.0), (20.0, 12.0), (45.0, 8.0), (70.0, 20.0), (90.0, 0.0)]
    spline = msp.add_spline(fit)
    msp.add_line((90.0, 0.0), (90.0, -30.0))
    msp.add_line((90.0, -30.0), (0.0, -30.0))
    msp.add_line((0.0, -30.0), (0.0, 0.0))
    doc.saveas(tmp_path / "wave.dxf")
    d = read_dxf(tmp_path / "wave.dxf")
    curve = np.array(
        [
            tuple(p)[:2]
            for p in spline.construction_tool().points(
                np.linspace(0.0, spline.construction_tool().max_t, 6000)
            )
        ]
    )
    ring = LineString(np.vstack([d.outline_m, d.outline_m[:1]]))
    stray = max(ring.distance(Point(p)) for p in curve * 1e-3)
    assert stray <= TOL_M
    dense = LineString(curve * 1e-3)
    top = d.outline_m[d.outline_m[:, 1] > 1e-6]  # the spline's own vertices
    assert max(dense.distance(Point(p)) for p in top) < 1e-8


def test_an_insert_rotated_and_scaled_and_a_drawing_in_inches(tmp_path):
    doc, msp = _doc()
    block = doc.blocks.new("PLATE", base_point=(5.0, 5.0))
    _bulged_rect(block, 20.0, 10.0, 4.0)
    msp.add_blockref(
        "PLATE", (100.0, 50.0), dxfattribs={"rotation": 30.0, "xscale": 2.5, "yscale": 2.5}
    )
    doc.saveas(tmp_path / "insert.dxf")
    d = read_dxf(tmp_path / "insert.dxf")
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    local = (_rounded_rect(20.0, 10.0, 4.0) - 5.0) * 2.5
    curve = local @ np.array([[c, s], [-s, c]]) + np.array([100.0, 50.0])
    on, stray = _off_curve(d.outline_m, curve * 1e-3)
    assert on < 1e-8 and stray <= TOL_M
    assert d.entity_names[0].startswith("LWPOLYLINE #") and "/PLATE" in d.entity_names[0]

    doc, msp = _doc(units.IN)
    msp.add_lwpolyline([(0, 0), (2, 0), (2, 1), (0, 1)], close=True)
    doc.saveas(tmp_path / "inch.dxf")
    d = read_dxf(tmp_path / "inch.dxf")
    assert d.units == "in"
    assert np.ptp(d.outline_m, axis=0) == pytest.approx([0.0508, 0.0254], abs=1e-12)
    with pytest.raises(DrawingError, match=r"says it is in in \(\$INSUNITS 1\), not mm"):
        read_dxf(tmp_path / "inch.dxf", units="mm")


def test_a_unitless_drawing_needs_its_units_said(tmp_path):
    doc, msp = _doc(0)
    msp.add_lwpolyline([(0, 0), (2, 0), (2, 1), (0, 1)], close=True)
    doc.saveas(tmp_path / "bare.dxf")
    with pytest.raises(DrawingError, match=r"unitless.*--units"):
        read_dxf(tmp_path / "bare.dxf")
    d = read_dxf(tmp_path / "bare.dxf", units="in")
    assert d.units_from == "said" and np.ptp(d.outline_m[:, 0]) == pytest.approx(0.0508)


def test_an_open_chain_is_refused_naming_its_entities_and_the_gap(tmp_path):
    doc, msp = _doc()
    doc.layers.add("CUT")
    at = {"layer": "CUT"}
    msp.add_line((0, 0), (50, 0), dxfattribs=at)
    msp.add_line((50, 0), (50, 30), dxfattribs=at)
    gap = msp.add_line((50, 30), (0.5, 30), dxfattribs=at)  # 0.5 mm short of the corner
    msp.add_line((0, 30), (0, 0), dxfattribs=at)
    doc.saveas(tmp_path / "open.dxf")
    with pytest.raises(DrawingError) as err:
        read_dxf(tmp_path / "open.dxf", layer="CUT")
    said = str(err.value)
    assert "does not close" in said and "0.5 mm" in said
    assert f"LINE #{gap.dxf.handle} (layer 'CUT')" in said
    with pytest.raises(DrawingError, match="no layer 'NONE'"):
        read_dxf(tmp_path / "open.dxf", layer="NONE")


def test_two_outer_loops_a_crossing_loop_and_a_branch_are_refused(tmp_path):
    doc, msp = _doc()
    a = msp.add_lwpolyline([(0, 0), (10, 0), (10, 10), (0, 10)], close=True)
    b = msp.add_lwpolyline([(20, 0), (30, 0), (30, 10), (20, 10)], close=True)
    doc.saveas(tmp_path / "two.dxf")
    with pytest.raises(DrawingError, match="2 outer loops") as err:
        read_dxf(tmp_path / "two.dxf")
    assert f"#{a.dxf.handle}" in str(err.value) and f"#{b.dxf.handle}" in str(err.value)
    # a layer of its own picks one
    doc, msp = _doc()
    bow = msp.add_lwpolyline([(0, 0), (10, 10), (10, 0), (0, 10)], close=True)
    doc.saveas(tmp_path / "bow.dxf")
    with pytest.raises(DrawingError, match=f"#{bow.dxf.handle}.*crosses itself"):
        read_dxf(tmp_path / "bow.dxf")
    doc, msp = _doc()
    for p, q in (
        ((0, 0), (10, 0)),
        ((10, 0), (10, 10)),
        ((10, 10), (0, 10)),
        ((0, 10), (0, 0)),
        ((10, 0), (20, 0)),
    ):
        msp.add_line(p, q)
    doc.saveas(tmp_path / "branch.dxf")
    with pytest.raises(DrawingError, match="3 ends meet at"):
        read_dxf(tmp_path / "branch.dxf")


def test_part_import_writes_a_part_file_that_records_its_drawing(tmp_path, capsys):
    doc, msp = _doc()
    _bulged_rect(msp, 30.0, 20.0, 5.0)
    msp.add_circle((0.0, 0.0), 4.0)
    msp.add_text("PART 7")  # (no outline: read past)
    doc.saveas(tmp_path / "bracket7.dxf")
    out = tmp_path / "parts" / "bracket7.toml"
    out.parent.mkdir()
    assert (
        main(
            [
                "part",
                "import",
                str(tmp_path / "bracket7.dxf"),
                "--thickness-mm",
                "5",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    said = capsys.readouterr().out
    assert "60.000 x 40.000 mm" in said and "1 hole(s)" in said and "1 TEXT" in said
    part = load_part(out)
    d = read_dxf(tmp_path / "bracket7.dxf")
    assert part.thickness_m == 0.005 and len(part.holes_m) == 1
    assert np.abs(part.outline_m - d.outline_m).max() < 1e-9  # (written to the nanometre)
    assert part.drawing.file == (tmp_path / "bracket7.dxf").resolve()
    assert part.drawing.sha256 == d.sha256
    # a drawing that fails is refused whole: no part file
    doc, msp = _doc()
    msp.add_line((0, 0), (1, 0))
    doc.saveas(tmp_path / "line.dxf")
    assert main(["part", "import", str(tmp_path / "line.dxf"), "--thickness-mm", "5"]) == 1
    assert not (tmp_path / "line.toml").exists()
    assert "does not close" in capsys.readouterr().err
