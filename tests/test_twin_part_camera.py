"""The part in the twin: its extruded mesh, seen by the scene's camera, carried by the
conveyor's belt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes import SCENES_DIR
from twin.files.part import load_part
from twin.files.scene import load_scene
from twin.files.toml import DataFileError
from twin.sim.cell import Cell
from twin.sim.meshes import part_mesh

from .cellscenes import part_scene_text, write_scene

PART = SCENES_DIR / "parts" / "bracket.toml"
HEIGHT_M = 0.6  # the camera above the part's bottom
FOV_DEG = 40.0
SIZE = (640, 480)


def _scene(tmp_path, scheme: str):
    text = part_scene_text(
        "bracket", scheme=scheme, camera_height_m=HEIGHT_M, fov_deg=FOV_DEG, size_px=SIZE
    )
    return load_scene(write_scene(tmp_path, scheme, text))


def _part_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of the part's orange."""
    r, g, b = (img[:, :, k].astype(int) for k in range(3))
    return (r > 150) & (g > 60) & (g < 170) & (b < 80)


def test_part_mesh_is_the_outline_extruded():
    part = load_part(PART)
    mesh = part_mesh(part)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(part.polygon.area * part.thickness_m, rel=1e-9)
    assert mesh.bounds[1][2] == pytest.approx(part.thickness_m)


def test_camera_sees_the_part_at_its_size(tmp_path):
    scene = _scene(tmp_path, "rail")
    part = scene.part.part
    with Cell(scene, scene.twin) as cell:
        img = cell.render()
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    mask = _part_pixels(img)
    # Pixels per metre on the part's top face, from the pinhole model.
    px_per_m = (SIZE[1] / 2) / ((HEIGHT_M - part.thickness_m) * math.tan(math.radians(FOV_DEG / 2)))
    expected = part.polygon.area * px_per_m**2
    assert mask.sum() == pytest.approx(expected, rel=0.06)
    # The hole shows the floor, not the part: its centre (-20, -20) mm in the part frame.
    cy, cx = SIZE[1] / 2, SIZE[0] / 2
    hole = (int(round(cy + 0.02 * px_per_m)), int(round(cx - 0.02 * px_per_m)))
    assert not mask[hole] and mask[int(cy), int(cx)]


def test_conveyor_carries_the_part(tmp_path):
    scene = _scene(tmp_path, "conveyor")
    part = scene.part.part
    px_per_m = (SIZE[1] / 2) / ((HEIGHT_M - part.thickness_m) * math.tan(math.radians(FOV_DEG / 2)))
    with Cell(scene, scene.twin) as cell:
        cell.reset((0.0,) * 6, 0.0)
        before = np.argwhere(_part_pixels(cell.render())).mean(axis=0)
        cell.reset((0.0,) * 6, 0.1)  # the belt 0.1 m along +x
        after = np.argwhere(_part_pixels(cell.render())).mean(axis=0)
    assert after[1] - before[1] == pytest.approx(0.1 * px_per_m, rel=0.03)
    assert abs(after[0] - before[0]) < 1.0


def test_bad_part_file_names_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nthickness_m = 0.01\noutline_mm = [[0.0, 0.0], [1.0, 1.0]]\n')
    with pytest.raises(DataFileError) as err:
        load_part(bad)
    assert err.value.key == "outline_mm"


def test_a_slot_the_camera_cannot_resolve_goes_into_the_record(tmp_path):
    """A capture of the bracket with a 2 px cut into it, blurred 1.8 px as a poor lens would:
    the vision reports the cut it closed (vision.NarrowFeatureWarning), and the capture
    keeps it for events.jsonl and summary.json; the sharp picture reports nothing."""
    import cv2

    from twin.camera.capture import Capture

    text = part_scene_text(
        "bracket", scheme="rail", camera_height_m=HEIGHT_M, fov_deg=FOV_DEG, size_px=SIZE
    )
    scene = load_scene(write_scene(tmp_path, "cut", text + "\n[vision]\ncapture_s = 1.0\n"))
    with Cell(scene, scene.twin) as cell:
        bgr = cell.render()[:, :, ::-1].copy()
    mask = _part_pixels(bgr[:, :, ::-1])
    ys, xs = np.nonzero(mask)
    top, x = int(ys.min()), int(np.median(xs[ys == ys.min()]))
    cut = bgr.copy()
    cut[top : top + 40, x : x + 2] = bgr[2, 2]  # a 2 px slot down from the top edge
    capture = Capture(scene, 0)
    sharp = capture.take(cut, 0.0, 0.0, None, "sharp_")
    assert sharp.narrow == () and "narrow_features" not in sharp.summary()
    blurred = cv2.GaussianBlur(cut, (0, 0), 1.8)
    shot = capture.take(blurred, 0.0, 0.0, None, "blurred_")
    assert shot.narrow and "gap or slot" in shot.narrow[0]
    assert shot.summary()["narrow_features"] == list(shot.narrow)


def _centroid_x_px(loop: np.ndarray) -> float:
    """The x of a closed polygon's centroid [px]."""
    x, y = loop[:, 0], loop[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    return float(((x + np.roll(x, -1)) * cross).sum() / (3.0 * cross.sum()))


def test_each_pixel_gathers_its_area_so_the_part_is_seen_between_pixels(tmp_path):
    """The L plate moved along the belt an eighth of a pixel at a time: the contour the
    vision finds moves with it. Rendered a sample per pixel (a hard edge, stepping at the
    pixels' centres) its centroid is off by up to a quarter of a pixel (measured 0.25);
    each pixel the mean of 3 x 3 samples (as a sensor's pixel gathers the light over its
    area), by no more than the sixth of a pixel its 8 bits and 3 x 3 samples resolve
    (measured 0.17); each edge pixel its exact share of the part (``area_edges``) through
    a lens of 0.8 px, by no more than a twentieth of a pixel (measured 0.024; 0.049
    without the lens: the vision's linear interpolation between pixels)."""
    from vision.contours import ContourSettings, find_part_contours

    worst = {}
    for name, keys in (
        ("one", "samples_per_px = 1"),
        ("3x3", "samples_per_px = 3"),
        ("area", "area_edges = true\nblur_px = 0.8"),
    ):
        size = f"size_px = [{SIZE[0]}, {SIZE[1]}]"
        text = part_scene_text(
            "lplate", scheme="conveyor", camera_height_m=HEIGHT_M, fov_deg=FOV_DEG, size_px=SIZE
        ).replace(size, f"{size}\n{keys}")
        scene = load_scene(write_scene(tmp_path, name, text))
        top = HEIGHT_M - scene.part.part.thickness_m
        px_per_m = (SIZE[1] / 2) / (top * math.tan(math.radians(FOV_DEG / 2)))
        # (as the runs take it: no smoothing of a render's staircase where a pixel
        # gathers its area, twin.camera.capture)
        settings = ContourSettings(smooth_px=0.0) if name != "one" else None
        seen = []
        with Cell(scene, scene.twin) as cell:
            for k in range(9):
                cell.reset((0.0,) * 6, k / 8 / px_per_m)
                seen.append(_centroid_x_px(find_part_contours(cell.render(), settings)[0]))
        moved = np.asarray(seen) - seen[0]
        worst[name] = float(np.abs(moved - np.arange(9) / 8).max())
    print("centroid off its shift [px]:", {k: round(v, 3) for k, v in worst.items()})
    assert worst["3x3"] <= 0.5 / 3 + 0.02
    assert worst["3x3"] < worst["one"]
    assert worst["area"] <= 0.05


def test_an_edge_pixel_is_given_the_share_of_its_area_the_part_covers():
    """twin.sim.imaging.coverage: a rectangle at quarter- and other pixel phases, and a
    triangle: every pixel's share exact (against the square's own arithmetic), the
    shares summing to the area, none outside 0 to 1."""
    from shapely.geometry import Polygon, box

    from twin.sim.imaging import coverage

    square = box(5.25, 3.6, 15.55, 16.35)  # (x0, y0, x1, y1) [px]
    cov, band = coverage(square, (24, 20))
    xs = np.arange(24)
    ys = np.arange(20)
    over_x = np.clip(np.minimum(xs + 0.5, 15.55) - np.maximum(xs - 0.5, 5.25), 0, 1)
    over_y = np.clip(np.minimum(ys + 0.5, 16.35) - np.maximum(ys - 0.5, 3.6), 0, 1)
    np.testing.assert_allclose(cov, np.outer(over_y, over_x), atol=1e-6)
    assert band[3, 10] and not band[10, 10]  # (the top edge's row; the middle)
    tri = Polygon([(2.2, 3.1), (18.7, 4.4), (9.9, 16.8)])
    cov, _ = coverage(tri, (24, 20))
    assert cov.min() >= 0.0 and cov.max() <= 1.0
    assert float(cov.sum()) == pytest.approx(tri.area, abs=1e-4)


def test_samples_per_px_is_checked(tmp_path):
    size = f"size_px = [{SIZE[0]}, {SIZE[1]}]"
    for bad in ("0", "2.5", "9"):
        text = part_scene_text("bracket", size_px=SIZE).replace(
            size, f"{size}\nsamples_per_px = {bad}"
        )
        with pytest.raises(DataFileError, match="samples_per_px"):
            load_scene(write_scene(tmp_path, "bad", text))


def test_the_lens_and_area_keys_are_checked(tmp_path):
    size = f"size_px = [{SIZE[0]}, {SIZE[1]}]"
    for key, bad in (("blur_px", "-0.5"), ("blur_px", "6.0"), ("area_edges", '"yes"')):
        text = part_scene_text("bracket", size_px=SIZE).replace(size, f"{size}\n{key} = {bad}")
        with pytest.raises(DataFileError, match=key):
            load_scene(write_scene(tmp_path, "bad", text))


def test_the_sensor_s_noise_is_seeded_and_as_large_as_asked(tmp_path):
    """[camera] noise_grey: each picture its own draw from noise_seed and its number (a
    run's pictures the same each time it runs), the belt's pixels spread by the sigma
    asked; a bad value names its key."""
    size = f"size_px = [{SIZE[0]}, {SIZE[1]}]"

    def pictures(keys: str, n: int = 2) -> list[np.ndarray]:
        text = part_scene_text("bracket", size_px=SIZE).replace(size, f"{size}\n{keys}")
        scene = load_scene(write_scene(tmp_path, f"noise{abs(hash(keys))}", text))
        with Cell(scene, scene.twin) as cell:
            cell.reset((0.0,) * 6, 0.0)
            return [cell.render().astype(float) for _ in range(n)]

    clean = pictures("")
    a1, a2 = pictures("noise_grey = 3.0\nnoise_seed = 7")
    b1, _ = pictures("noise_grey = 3.0\nnoise_seed = 8")
    again, _ = pictures("noise_grey = 3.0\nnoise_seed = 7")
    assert np.array_equal(clean[0], clean[1])
    assert np.array_equal(a1, again) and not np.array_equal(a1, a2)
    assert not np.array_equal(a1, b1)
    corner = (slice(0, 40), slice(0, 40))  # the belt's (the part is in the middle)
    spread = float(np.std(a1[corner] - clean[0][corner]))
    assert spread == pytest.approx(3.0, rel=0.1), spread
    for key, bad in (("noise_grey", "-1"), ("noise_seed", "1.5")):
        text = part_scene_text("bracket", size_px=SIZE).replace(size, f"{size}\n{key} = {bad}")
        with pytest.raises(DataFileError, match=key):
            load_scene(write_scene(tmp_path, "bad", text))
