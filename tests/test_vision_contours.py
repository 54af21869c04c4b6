"""Part contours from images the twin renders of parts of known geometry, with noise, blur
and uneven light added: the extracted contour against the true outline, in millimetres."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from shapely.geometry import Point

from twin.files.scene import load_scene
from twin.sim.cell import Cell
from vision import (
    CalibrationError,
    CameraModel,
    NoPartError,
    PartCutError,
    VisionError,
    find_part_contours,
)

from .cellscenes import part_scene_text, write_scene

SIZE = (1280, 960)
HEIGHT_M = 0.5
FOV_DEG = 38.0


def _scene(tmp_path, part: str, position=(-0.8, 0.8), yaw_deg=17.0):
    text = part_scene_text(
        part,
        position=(position[0], position[1], 0.0),
        yaw_deg=yaw_deg,
        camera_at=(-0.78, 0.81),
        camera_height_m=HEIGHT_M,
        fov_deg=FOV_DEG,
        size_px=SIZE,
    )
    return load_scene(write_scene(tmp_path, part, text))


def _render(scene) -> np.ndarray:
    with Cell(scene, scene.twin) as cell:
        cell.reset((0.3, 0.5, -1.5, 0.0, 1.0, 0.0), 0.0)
        return cell.render()[:, :, ::-1].copy()  # BGR, as OpenCV reads images


def _spoil(bgr: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A light gradient (0.6 to 1.25 across, 1.1 to 0.9 down), blur and sensor noise."""
    g = bgr.astype(np.float32)
    h, w = g.shape[:2]
    ramp = np.linspace(0.6, 1.25, w, dtype=np.float32)[None, :, None]
    ramp = ramp * np.linspace(1.1, 0.9, h, dtype=np.float32)[:, None, None]
    g = cv2.GaussianBlur(g * ramp, (0, 0), 1.2)
    g += rng.normal(0.0, 6.0, g.shape).astype(np.float32)
    return np.clip(g, 0, 255).astype(np.uint8)


def _errors_mm(scene, contour_px: np.ndarray) -> np.ndarray:
    placed = scene.part
    cam = CameraModel.look_at(
        scene.camera.position_m, scene.camera.target_m, scene.camera.up, FOV_DEG, SIZE
    )
    pts = cam.pixels_to_plane(contour_px, placed.part.thickness_m)
    c, s = math.cos(-placed.yaw_rad), math.sin(-placed.yaw_rad)
    d = pts[:, :2] - np.asarray(placed.position_m[:2])
    local = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])
    ring = placed.part.polygon.exterior
    return np.array([ring.distance(Point(x, y)) for x, y in local]) * 1000.0


@pytest.mark.parametrize("part", ["bracket", "lplate", "cam"])
def test_contour_within_half_a_millimetre_on_spoiled_renders(tmp_path, part):
    scene = _scene(tmp_path, part)
    bgr = _spoil(_render(scene), np.random.default_rng(3))
    for image in (bgr, 255 - bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)):  # either polarity
        contours = find_part_contours(image)
        assert len(contours) == 1 and contours[0].shape[1] == 2
        err = _errors_mm(scene, contours[0])
        assert err.mean() <= 0.5 and err.max() <= 1.5, (err.mean(), err.max())


def test_several_parts_come_largest_first(tmp_path):
    a = _render(_scene(tmp_path, "bracket", position=(-0.86, 0.81), yaw_deg=0.0))
    b = _render(_scene(tmp_path, "lplate", position=(-0.68, 0.81), yaw_deg=0.0))
    both = np.where(b.sum(axis=2, keepdims=True) > a.sum(axis=2, keepdims=True), b, a)
    contours = find_part_contours(both)
    assert len(contours) == 2
    areas = [cv2.contourArea(c.astype(np.float32)) for c in contours]
    assert areas[0] > areas[1]


def test_clear_errors(tmp_path):
    belt = np.full((480, 640, 3), 40, np.uint8)
    with pytest.raises(NoPartError, match="no part in view"):
        find_part_contours(belt)
    cut = belt.copy()
    cut[200:300, 600:640] = 220  # a part running off the right edge
    with pytest.raises(PartCutError, match="border"):
        find_part_contours(cut)
    for not_image in ("image.png", np.zeros((4, 4)), np.zeros((10, 10, 2)), None):
        with pytest.raises(VisionError):
            find_part_contours(not_image)
    cam = CameraModel.look_at((0, 0, 1), (0, 0, 0), (0, 1, 0), 40.0, (640, 480))
    with pytest.raises(CalibrationError, match="640 x 480"):
        cam.check_image(np.zeros((960, 1280, 3), np.uint8))


def test_a_thick_part_off_the_camera_s_axis_is_not_taken_for_its_sides(tmp_path):
    """The L plate (8 mm thick) 0.15 m off the camera's axis shows the faces of its sides
    turned towards the camera: on the top's plane the silhouette is 2.4 mm too large
    there. Its top and bottom together give the outline back."""
    scene = _scene(tmp_path, "lplate", position=(-0.63, 0.81), yaw_deg=17.0)
    image = _render(scene)
    contour = find_part_contours(image)[0]
    placed = scene.part
    cam = CameraModel.look_at(
        scene.camera.position_m, scene.camera.target_m, scene.camera.up, FOV_DEG, SIZE
    )
    thick = placed.part.thickness_m
    top_only = _errors_mm(scene, contour)
    both = cam.silhouette_to_part(contour, thick, thick)
    assert np.allclose(both[:, 2], thick)
    c, s = math.cos(-placed.yaw_rad), math.sin(-placed.yaw_rad)
    d = both[:, :2] - np.asarray(placed.position_m[:2])
    local = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])
    ring = placed.part.polygon.exterior
    err = np.array([ring.distance(Point(x, y)) for x, y in local]) * 1000.0
    assert top_only.max() > 1.5, top_only.max()
    # the largest at the concave corner, which the sides seen partly fill (0.53 mm)
    assert err.mean() <= 0.15 and err.max() <= 0.65, (err.mean(), err.max())
    # 0 thick: the top's plane alone
    assert np.allclose(
        cam.silhouette_to_part(contour, thick, 0.0), cam.pixels_to_plane(contour, thick)
    )


def test_a_darker_side_face_beside_a_blurred_edge_leaves_the_edge_where_it_is():
    """A part's side face seen beside its left edge, darker than its top (a strip 5 px
    wide at 110 between the belt's 40 and the top's 160), the whole through a lens's blur
    of 1 px: the edge is taken where the grey crosses halfway between the belt and the
    side face there, not the whole part's halfway (which the blurred step from the belt
    to the side face reaches a pixel inside: measured 1.12 px without, 0.017 with)."""
    from vision import find_part_contours

    n = 8  # rendered 8 times the size, each pixel the mean of its 8 x 8
    hi = np.full((200 * n, 200 * n), 40.0, np.float32)
    x0, x1, y0, y1 = 60 * n + 3, 140 * n, 50 * n, 150 * n  # (the edges at 1/8 px)
    hi[y0:y1, x0:x1] = 160.0
    hi[y0:y1, x0 : x0 + 5 * n] = 110.0
    img = cv2.resize(hi, (200, 200), interpolation=cv2.INTER_AREA)
    img = np.clip(np.rint(cv2.GaussianBlur(img, (0, 0), 1.0)), 0, 255).astype(np.uint8)
    loop = find_part_contours(img)[0]
    # a pixel's centre at x covers x - 0.5 .. x + 0.5: the fine column c starts at
    # c / 8 - 0.5
    left, right = x0 / n - 0.5, x1 / n - 0.5
    middle = (loop[:, 1] > 70) & (loop[:, 1] < 130)
    seen_left = loop[middle & (loop[:, 0] < 100), 0]
    seen_right = loop[middle & (loop[:, 0] > 100), 0]
    assert abs(float(np.mean(seen_left)) - left) < 0.05, (np.mean(seen_left), left)
    assert abs(float(np.mean(seen_right)) - right) < 0.05, (np.mean(seen_right), right)


def test_a_loop_begins_at_its_top_left_turned_as_asked_as_numpys_steps_do():
    # loops whose rounded y ties at the top (quantised, and off by less than the
    # rounding, or repeated), either way round, moved: numpy's area, reversal, lexsort's
    # first
    from vision.isoline import begun_at_top, signed_area

    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(3, 60))
        t = np.sort(rng.uniform(0.0, 2.0 * math.pi, n)) * rng.choice([1.0, -1.0])
        loop = np.column_stack([np.cos(t), np.round(np.sin(t), 1)]) * 40.0 + 100.0
        loop[:, 1] += rng.choice([0.0, 1e-8], n)  # (ties once rounded to 6 decimals)
        loop = np.repeat(loop, rng.choice([1, 2], n, p=[0.7, 0.3]), axis=0)  # (and whole)
        sign, at = float(rng.choice([1.0, -1.0])), tuple(rng.uniform(0.0, 500.0, 2))
        moved = loop + at
        if signed_area(moved) * sign < 0:
            moved = moved[::-1]
        ry = np.round(moved[:, 1], 6)
        top = np.flatnonzero(ry == ry.min())
        first = int(top[np.argmin(moved[top, 0])])
        want = np.concatenate([moved[first:], moved[:first]])
        assert np.array_equal(begun_at_top(loop, sign, *at), want)


def test_the_belts_noise_is_numpys_median_of_distances_from_the_median():
    # the robust sigma from one sort (the distances' middle merged, not sorted again),
    # against np.median's, to the bit: odd and even counts, ties, all one value
    from vision.light import _noise

    rng = np.random.default_rng(13)
    for n in (16, 17, 101, 1000, 8000, 7999):
        for d in (
            rng.normal(0.0, 0.02, n),
            rng.integers(-3, 4, n) / 64.0,
            np.full(n, 0.25),
            np.concatenate([rng.normal(0.0, 0.01, n - 5), [5.0] * 5]),  # (a few far off)
        ):
            d = d.astype(np.float32)
            spread = np.median(np.abs(d - np.median(d)))
            assert _noise(d) == float(1.4826 * spread / math.sqrt(2.0)), n
    assert _noise(np.zeros(15, np.float32)) == 0.0  # (too few samples)


def test_the_polarity_is_the_border_count_numpy_made():
    # at most half the view's border set (its first and last rows and columns, corners
    # twice): the part is the light side; against numpy's count, one-row and one-column
    # masks among them, and a border exactly half set
    from vision.pixelwise import _border_half_clear

    rng = np.random.default_rng(14)
    for shape in [(1, 1), (1, 7), (7, 1), (2, 2), (5, 9), (240, 320)]:
        for share in (0.0, 0.3, 0.5, 0.7, 1.0):
            mask = np.where(rng.random(shape) < share, 255, 0).astype(np.uint8)
            border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
            want = 2 * np.count_nonzero(border) <= border.size
            assert _border_half_clear(mask) == want, (shape, share)
    half = np.zeros((4, 4), np.uint8)
    half[:, :2] = 255  # (8 of the 16 border places set: still the light part)
    more = half.copy()
    more[0, 2] = 255  # (9 of 16: the dark part)
    assert _border_half_clear(half) and not _border_half_clear(more)
