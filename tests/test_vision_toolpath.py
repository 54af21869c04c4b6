"""Tool paths from contours, the path file, and the plan command on a twin render."""

from __future__ import annotations

import dataclasses
import json
import math

import cv2
import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from control.path import SplinePath
from control.program_device import ProgramDevice
from twin.cli import main
from twin.files.scene import load_scene
from twin.sim.cell import Cell
from vision import VisionError
from vision.plan import load_path_file
from vision.toolpath import ToolPathSettings, tool_path

from .cellscenes import part_scene_text, write_scene

SQUARE = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])


def test_fixed_b_keeps_its_direction_and_the_contour_starts_where_asked():
    st = ToolPathSettings(
        pieces=39, tilt_deg=15.0, b_mode="fixed", b_azimuth_deg=30.0, start_near_m=(0.2, 0.05)
    )
    _, contour, _ = tool_path(SQUARE, 0.0, st)
    r, a, b = contour.r[:-1], contour.a[:-1], contour.b[:-1]
    assert np.allclose(np.einsum("ij,ij->i", a, b), 0, atol=1e-12)
    assert np.allclose(np.linalg.norm(b, axis=1), 1)
    # b is the fixed direction made perpendicular to a: its azimuth stays near 30 deg
    # (a tilts 15 deg, so the projection turns it by a little) and never turns round
    az = np.degrees(np.arctan2(b[:, 1], b[:, 0]))
    assert np.all(np.abs(az - 30.0) < 6.0)
    # the first knot is the contour's point nearest (0.2, 0.05): the middle of x = 0.1
    assert np.allclose(r[0, :2], [0.1, 0.05], atol=1e-9)
    # a b along the tool axis cannot be made perpendicular to it
    with pytest.raises(ValueError):
        ToolPathSettings(b_mode="sideways")


def test_a_fixed_tilt_keeps_the_tool_axis_one_direction_round_the_contour():
    st = ToolPathSettings(
        pieces=39, tilt_deg=20.0, tilt_mode="fixed", tilt_azimuth_deg=120.0, b_mode="fixed"
    )
    approach, contour, ret = tool_path(SQUARE, 0.0, st)
    want = [
        math.sin(math.radians(20)) * math.cos(math.radians(120)),
        math.sin(math.radians(20)) * math.sin(math.radians(120)),
        -math.cos(math.radians(20)),
    ]
    for seg in (approach, contour, ret):
        assert np.allclose(seg.a, want, atol=1e-12)
    # with b fixed too the tool's whole orientation is one: the wrist need not turn
    assert np.allclose(contour.b, contour.b[0], atol=1e-12)
    # across the path the same tilt leans round the square: four directions
    across = tool_path(SQUARE, 0.0, dataclasses.replace(st, tilt_mode="across"))[1]
    lean = np.degrees(np.arctan2(across.a[:, 1], across.a[:, 0]))
    assert np.ptp(lean) > 180.0
    with pytest.raises(ValueError, match="tilt_mode"):
        ToolPathSettings(tilt_mode="radial")


def test_offset_knots_lie_on_the_offset_curve_with_an_orthonormal_tool_frame():
    st = ToolPathSettings(offset_m=0.005, pieces=39, tilt_deg=10.0, approach_m=0.05)
    # a clockwise, densely sampled square: the path must still run counter-clockwise
    dense = np.vstack([np.linspace(SQUARE[i], SQUARE[(i + 1) % 4], 50) for i in range(4)])
    approach, contour, ret = tool_path(dense[::-1], 0.02, st)
    r, a, b = contour.r[:-1], contour.a[:-1], contour.b[:-1]
    assert len(r) == 39 and np.allclose(contour.r[-1], contour.r[0])
    square = Polygon(SQUARE)
    dist = np.array([square.exterior.distance(Point(x, y)) for x, y, _ in r])
    assert np.allclose(dist, 0.005, atol=2e-4)  # simplification tolerance 0.1 mm
    assert np.allclose(r[:, 2], 0.02)
    assert np.allclose(np.linalg.norm(a, axis=1), 1) and np.allclose(np.linalg.norm(b, axis=1), 1)
    assert np.allclose(np.einsum("ij,ij->i", a, b), 0, atol=1e-12)
    assert np.allclose(a[:, 2], -math.cos(math.radians(10.0)))
    ahead = np.roll(r, -1, axis=0) - r
    assert np.all(np.einsum("ij,ij->i", ahead, b) > 0)  # b along the travel
    x, y = r[:, 0] - 0.05, r[:, 1] - 0.05
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise
    # at every knot the tool tip leans out of the part, across the path, by the tilt:
    # 10 mm along a the tip is 10 sin(10 deg) = 1.74 mm further from the edge
    lean = np.array(
        [
            square.exterior.distance(Point(*(p[:2] + 0.01 * q[:2])))
            - square.exterior.distance(Point(*p[:2]))
            for p, q in zip(r, a, strict=True)
        ]
    )
    assert np.all(lean > 0.9 * 0.01 * math.sin(math.radians(10.0)))
    assert np.allclose(approach.r[0], r[0] + [0, 0, 0.05]) and np.allclose(ret.r[-1], approach.r[0])


def test_a_degenerate_contour_is_refused():
    with pytest.raises(VisionError, match="no area"):
        tool_path(np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]]), 0.0)
    with pytest.raises(VisionError, match="leaves no single contour"):
        tool_path(SQUARE, 0.0, ToolPathSettings(offset_m=-0.06))
    for bad in (-1e-4, math.nan, math.inf):  # (GEOS refused a negative one; NaN it took)
        with pytest.raises(ValueError, match="simplify_m must be 0 or more"):
            ToolPathSettings(simplify_m=bad)


def _scene_file(tmp_path):
    text = part_scene_text(
        "cam",
        yaw_deg=30.0,
        camera_at=(-0.78, 0.81),
        camera_height_m=0.5,
        fov_deg=38.0,
        size_px=(1280, 960),
    )
    return write_scene(tmp_path, "plan", text)


def test_plan_command_writes_a_path_the_program_device_streams(tmp_path, capsys):
    scene_path = _scene_file(tmp_path)
    scene = load_scene(scene_path)
    with Cell(scene, scene.twin) as cell:
        cell.reset((0.3, 0.5, -1.5, 0.0, 1.0, 0.0), 0.0)
        image = cell.render()[:, :, ::-1]
    img_path = tmp_path / "view.png"
    cv2.imwrite(str(img_path), image)
    out = tmp_path / "cam.json"
    argv = ["plan", str(img_path), "--scene", str(scene_path), "-o", str(out), "--offset-mm", "2"]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["format"] == "twincell-path/1" and len(data["segments"]) == 3
    assert (tmp_path / "cam.overlay.png").stat().st_size > 10_000
    # The knots are 2 mm outside the true outline (the part frame: position, yaw).
    segments = load_path_file(out)
    knots = segments[1].r[:-1]
    c, s = math.cos(-math.radians(30.0)), math.sin(-math.radians(30.0))
    d = knots[:, :2] - [-0.8, 0.8]
    local = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])
    ring = scene.part.part.polygon.exterior
    dist_mm = np.array([ring.distance(Point(x, y)) for x, y in local]) * 1000
    assert np.all(np.abs(dist_mm - 2.0) < 1.0)
    # The program device streams it to the end.
    path = SplinePath()
    for w in segments:
        path.append(w)
    path.finish()
    pd = ProgramDevice(path, 0.05, 0.01, (0, -1, 1))
    for _ in range(100_000):
        if pd.step().done:
            break
    assert pd.s_m == pytest.approx(path.length_m)
    # --tilt-azimuth-deg leans the tool one way all round (the path above: 0 tilt)
    assert len({tuple(np.round(a, 9)) for a in segments[1].a}) == 1
    leaned = tmp_path / "leaned.json"
    argv = [*argv[:4], "-o", str(leaned), "--tilt-deg", "10", "--tilt-azimuth-deg", "90"]
    assert main(argv) == 0
    a = load_path_file(leaned)[1].a
    tilt = math.radians(10.0)
    assert np.allclose(a, [0.0, math.sin(tilt), -math.cos(tilt)], atol=1e-12)
    # A file that is not an image is a clear error.
    bad = tmp_path / "bad.png"
    bad.write_text("not an image")
    assert main(["plan", str(bad), "--scene", str(scene_path), "-o", str(tmp_path / "x.json")]) == 1
    assert "not an image" in capsys.readouterr().err
    for flag in ("--turn-mm", "--thickness-mm"):  # a negative length is named
        args = ["plan", str(bad), "--scene", str(scene_path), "-o", str(tmp_path / "x.json")]
        assert main([*args, flag, "-2"]) == 1
        assert f"{flag} must be 0 or more" in capsys.readouterr().err


def test_a_path_within_its_tolerance_of_the_contour_with_few_knots():
    """The default job's two parts, a disk and a square: the program device's spline
    through the knots stays within path_tolerance_m of the contour (checked every 0.2 mm
    and at the contour's vertices); a looser tolerance takes fewer knots; the paper's 39
    even pieces cut the L plate's corners by far more."""
    from scenes import SCENES_DIR
    from vision.toolpath import contour_path_error

    scene = load_scene(SCENES_DIR / "rv2fb_cell.toml")
    disk = np.array([[0.03 * math.cos(t), 0.03 * math.sin(t)] for t in np.linspace(0, 6.2, 300)])
    outlines = [p.part.outline_m for p in scene.parts] + [disk, SQUARE]
    for outline in outlines:
        knots = []
        for tol in (5e-5, 2e-4):
            st = ToolPathSettings(pieces=None, path_tolerance_m=tol)
            segments = tool_path(outline, 0.0, st)
            assert contour_path_error(outline, segments, st) <= tol + 1e-7
            knots.append(len(segments[1].r) - 1)
        assert knots[1] <= knots[0]
    lplate = scene.parts[1].part.outline_m
    even = ToolPathSettings(pieces=39)
    segments = tool_path(lplate, 0.0, even)
    assert len(segments[1].r) - 1 == 39
    assert contour_path_error(lplate, segments, even) > 1e-3


def test_within_a_tolerance_the_approach_lands_level_and_the_paper_s_dives(tmp_path):
    """Through the program device's own splines (each continuing the last one's end
    tangent). The paper's path (pieces) comes straight down onto the start, and its
    contour turns level by diving under it (1.66 mm into the default job's part); a path
    within a tolerance lands: down to 1 mm above the start, turning onto the contour's
    tangent there, never below the contour's height, and a path file keeps that."""
    disk = np.array([[0.03 * math.cos(t), 0.03 * math.sin(t)] for t in np.linspace(0, 6.2, 200)])
    for outline in (SQUARE, disk):
        segments = tool_path(outline, 0.01, ToolPathSettings(pieces=None, start_near_m=(0.05, -1)))
        approach = segments[0]
        assert approach.label == ("approach", "landing", "start")
        assert approach.end_tangent is not None and abs(approach.end_tangent[2]) < 1e-12
        path = SplinePath()
        for w in segments:
            path.append(w)
        assert min(r[2] for r in path.r_list) >= 0.01 - 1e-9
        paper = tool_path(outline, 0.01, ToolPathSettings(pieces=39, start_near_m=(0.05, -1)))
        assert paper[0].end_tangent is None
        path = SplinePath()
        for w in paper:
            path.append(w)
        assert min(r[2] for r in path.r_list) < 0.01 - 0.3e-3
    from vision.plan import write_path_file

    st = ToolPathSettings(pieces=None)
    write_path_file(tmp_path / "p.json", segments, disk, st, {"test": "disk"})
    back = load_path_file(tmp_path / "p.json")
    assert np.allclose(back[0].end_tangent, segments[0].end_tangent)
    assert back[1].end_tangent is None
    saved = json.loads((tmp_path / "p.json").read_text())
    assert 0.0 < saved["path_error_mm"] <= 0.05 + 1e-4


def test_the_tilt_turns_through_a_sharp_corner_over_its_turn_length():
    """The L plate within a tolerance: knots a fraction of a millimetre apart round each
    corner. The tilt's direction turns over ``turn_m`` of contour (a Gaussian of sigma
    turn / 4 on the heading: a 90 degree corner at most (pi / 2) / (sigma sqrt(2 pi))
    rad per metre), where the spline's own heading at the knots turns in a millimetre;
    the tool's position is the same either way."""
    from scenes import SCENES_DIR

    lplate = load_scene(SCENES_DIR / "rv2fb_cell.toml").parts[1].part.outline_m

    def turn_rate(st: ToolPathSettings) -> tuple[float, np.ndarray]:
        c = tool_path(lplate, 0.0, st)[1]
        az = np.unwrap(np.arctan2(c.a[:, 1], c.a[:, 0]))
        ds = np.linalg.norm(np.diff(c.r, axis=0), axis=1)
        return float(np.max(np.abs(np.diff(az)) / ds)), c.r

    for turn in (0.02, 0.04):
        rate, r = turn_rate(ToolPathSettings(pieces=None, tilt_deg=20.0, turn_m=turn))
        sigma = turn / 4.0
        assert rate <= 1.1 * (math.pi / 2) / (sigma * math.sqrt(2 * math.pi)), (turn, rate)
    sharp, r0 = turn_rate(ToolPathSettings(pieces=None, tilt_deg=20.0, turn_m=0.0))
    assert sharp > 1000.0  # rad/m: a quarter turn within 1.5 mm
    assert np.array_equal(r, r0)
    # the default: the tolerance's 20 mm, the paper's pieces' own heading
    assert ToolPathSettings(pieces=None).turn_length_m == 0.02
    assert ToolPathSettings(pieces=39).turn_length_m == 0.0
    with pytest.raises(ValueError, match="turn_m"):
        ToolPathSettings(turn_m=-1.0)


def test_the_periodic_slopes_are_scipys_periodic_splines():
    """vision.toolpath.periodic_slopes against scipy's periodic CubicSpline, on uneven
    knots from 1 to 200 pieces (the compiled solve from 3, dense below)."""
    from scipy.interpolate import CubicSpline

    from vision.splines import periodic_slopes

    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 4, 5, 39, 200):
        x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 2.0, n))])
        y = rng.normal(size=(n + 1, 2))
        y[-1] = y[0]
        ref = CubicSpline(x, y, bc_type="periodic")(x[:-1], 1)
        assert np.abs(periodic_slopes(x, y) - ref).max() < 1e-10


def test_the_kept_points_are_geos_simplify_own_to_the_bit():
    # noisy circles of a point a pixel, and stars: the points shapely's simplify keeps,
    # ring for ring, wherever they make a valid polygon (else GEOS repairs it: asked)
    import shapely

    from vision.simplify import ring_kept
    from vision.toolpath import _simplified

    rng = np.random.default_rng(3)
    rings = []
    for _ in range(60):
        n = int(rng.integers(8, 1500))
        t = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
        r = 1.0 + 0.02 * rng.standard_normal(n)
        rings.append(np.column_stack([r * np.cos(t), r * np.sin(t)]) * rng.uniform(0.01, 0.2))
    for _ in range(20):
        t = np.linspace(0.0, 2.0 * math.pi, int(rng.integers(20, 300)), endpoint=False)
        r = 1.0 + 0.5 * np.sin(7 * t)
        rings.append(0.05 * np.column_stack([r * np.cos(t), r * np.sin(t)]))
    compared = dropped_start = 0
    for ring in rings:
        for tol in (2e-5, 1e-4, 1e-3, 5e-3):
            theirs = shapely.simplify(shapely.polygons(ring), tol, preserve_topology=False)
            ours = _simplified(ring, tol)
            assert shapely.equals_exact(ours, theirs, tolerance=0.0)
            kept = ring_kept(ring, tol)
            if len(kept) >= 4 and shapely.is_valid(shapely.polygons(kept)):
                coords = shapely.get_coordinates(shapely.get_exterior_ring(theirs))
                assert np.array_equal(kept, coords)
                compared += 1
                dropped_start += not np.array_equal(kept[0], ring[0])
    assert compared > 250 and dropped_start > 20  # (the ring's own last step exercised)


def test_a_ring_proven_simple_is_one_geos_finds_valid():
    # random rings (most cross themselves), star shapes, rings touching themselves at a
    # point or nearly (1e-16 to 1e-6 apart), a point repeated, a straight turn, scaled
    # and moved far; and simplified noisy contours: proven simple only where GEOS finds
    # the polygon valid, and the simplified contours all proven (they are short)
    import shapely

    from vision.simplify import proven_simple, ring_kept

    rng = np.random.default_rng(8)
    rings = [rng.uniform(-1.0, 1.0, (int(rng.integers(3, 30)), 2)) for _ in range(1500)]
    for _ in range(500):
        t = np.sort(rng.uniform(0.0, 2.0 * math.pi, int(rng.integers(3, 60))))
        r = rng.uniform(0.2, 1.0, t.size)
        rings.append(np.column_stack([r * np.cos(t), r * np.sin(t)]))
    t = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
    circle = np.column_stack([np.cos(t), np.sin(t)])
    for _ in range(300):
        k = int(rng.integers(2, 10))
        gap = float(rng.choice([0.0, 1e-16, 1e-14, 1e-12, 1e-9, 1e-6]))
        rings.append(np.vstack([circle[:k], rng.uniform(-gap, gap, (1, 2)), circle[k:], [[0, 0]]]))
        repeated, straight = circle.copy(), circle.copy()
        repeated[k] = repeated[k - 1]
        straight[k] = 0.5 * (circle[k - 1] + circle[k + 1])
        rings += [repeated, straight, circle * 10 ** rng.uniform(-3, 3) + rng.uniform(-99, 99, 2)]
    simplified = []
    for _ in range(200):
        t = np.sort(rng.uniform(0.0, 2.0 * math.pi, int(rng.integers(50, 1500))))
        lobes = 1.0 + rng.uniform(0.0, 0.9) * np.cos(int(rng.integers(2, 9)) * t)
        r = 0.05 * lobes + 1e-5 * rng.standard_normal(t.size)
        kept = ring_kept(np.column_stack([r * np.cos(t), r * np.sin(t)]), 1e-4)
        simplified.append(kept)
    proven = valid = 0
    for ring in rings + simplified:
        closed = np.vstack([ring, ring[:1]]) if not np.array_equal(ring[0], ring[-1]) else ring
        ok = bool(shapely.is_valid(shapely.polygons(closed)))
        if proven_simple(closed):
            assert ok, closed.tolist()
            proven += 1
        valid += ok
    assert all(proven_simple(k) for k in simplified)
    assert proven > 0.6 * valid and valid < len(rings)  # (both answers, most valid proven)


def test_the_offset_ring_is_geos_repair_offset_and_orientation_to_the_bit():
    # noisy lobed rings, either way round, offset out and in (and not at all; in by
    # 30 mm, most split or vanish): the ring the tool follows against the GEOS calls it
    # skips (the repair by a buffer of 0, shapely's orientation), point for point; the
    # same error where one is raised
    import shapely

    from vision.toolpath import _ring, _simplified

    def theirs(pts, st):
        poly = shapely.buffer(_simplified(pts, st.simplify_m), 0.0)
        if shapely.get_type_id(poly) != 3 or shapely.area(poly) < 1e-8:
            raise VisionError("no area")
        if st.offset_m:
            poly = shapely.buffer(poly, st.offset_m, quad_segs=8, join_style="round")
            if shapely.is_empty(poly) or shapely.get_type_id(poly) != 3:
                raise VisionError("no single contour")
        poly = shapely.orient_polygons(poly, exterior_cw=False)
        return shapely.get_coordinates(shapely.get_exterior_ring(poly))

    rng = np.random.default_rng(5)
    compared = refused = 0
    for _ in range(200):
        n = int(rng.integers(20, 800))
        t = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
        lobes = 1.0 + rng.uniform(0.0, 0.9) * np.cos(int(rng.integers(2, 9)) * t)
        r = 0.05 * lobes + rng.choice([1e-6, 1e-4, 3e-4]) * rng.standard_normal(n)
        pts = np.column_stack([r * np.cos(t), r * np.sin(t)]) + rng.uniform(-1.0, 1.0, 2)
        if rng.random() < 0.3:
            pts = pts[::-1].copy()
        st = ToolPathSettings(
            offset_m=float(rng.choice([0.003, -0.003, 0.01, -0.01, -0.03, 0.0])),
            simplify_m=float(rng.choice([5e-5, 1e-4, 3e-4])),
        )
        try:
            want = theirs(pts, st)
        except VisionError:
            with pytest.raises(VisionError):
                _ring(pts, st)
            refused += 1
            continue
        got = _ring(pts, st)
        assert got.shape == want.shape and np.array_equal(got, want)
        compared += 1
    assert compared > 120 and refused > 10, (compared, refused)


def test_the_knots_and_tangents_are_numpys_interp_linspace_and_norm_to_the_bit():
    # rings with uneven and repeated points: the compiled knots and tangents against
    # numpy's steps they replace, at even arc lengths and at uneven ones
    from vision.splines import _arc, _closed_spline, _even_spline, periodic_slopes

    rng = np.random.default_rng(11)
    for _ in range(40):
        n = int(rng.integers(8, 200))
        t = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
        ring = np.column_stack([np.cos(t), 0.6 * np.sin(t)]) * rng.uniform(0.02, 0.3)
        ring = np.repeat(ring, rng.choice([1, 2], n, p=[0.9, 0.1]), axis=0)
        ring = np.vstack([ring, ring[:1]])
        s = _arc(ring)
        pieces = int(rng.integers(5, 60))
        inner = np.concatenate([rng.uniform(0.0, s[-1], pieces - 4), rng.choice(s[1:-1], 3)])
        uneven = np.unique(np.concatenate([[0.0], inner, [s[-1]]]))  # (some at the points)
        for u, (knots, tangents) in (
            (np.linspace(0.0, s[-1], pieces + 1), _even_spline(ring, pieces)[1]),
            (uneven, _closed_spline(ring, uneven)),
            (uneven - 0.01 * s[-1], _closed_spline(ring, uneven - 0.01 * s[-1])),  # (before 0)
        ):
            want = np.column_stack([np.interp(u, s, ring[:, k]) for k in range(2)])
            want[-1] = want[0]
            d = periodic_slopes(u, want)
            assert np.array_equal(knots, want[:-1])
            assert np.array_equal(tangents, d / np.linalg.norm(d, axis=1, keepdims=True))
        assert np.array_equal(_even_spline(ring, pieces)[0], np.linspace(0.0, s[-1], pieces + 1))
