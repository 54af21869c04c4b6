"""The twin camera's optics (twin.sim.optics): a calibrated lens's distortion applied to
the twin's picture, so that the vision, undistorting with the same calibration, sees the
part where it is; the light's gradient, the corners' fall-off, the gain and the belt's
texture (riding with the belt), each as the scene asks, the vision still placing the
part; and the scene's keys checked."""

from __future__ import annotations

import numpy as np
import pytest

from scenes import SCENES_DIR
from twin.files.scene import load_scene
from twin.files.toml import DataFileError
from twin.sim.cell import Cell
from vision.contours import find_parts
from vision.toolpath import polyline_distances

from .recordings import Q_AWAY

BASE = SCENES_DIR / "rv2fb_cell.toml"


def _scene(folder, camera_keys: str):
    (folder / "s.toml").write_text(f'base = "{BASE}"\n[camera]\n{camera_keys}')
    return load_scene(folder / "s.toml")


def _picture(scene, q7_m: float = 0.0) -> np.ndarray:
    with Cell(scene, scene.twin) as cell:
        cell.show_part(0, q7_m)
        cell.reset(Q_AWAY, q7_m)
        return cell.render()[:, :, ::-1].copy()


def _seen_off_mm(scene, image: np.ndarray, q7_m: float = 0.0) -> tuple[float, float]:
    """The cover's contour the vision finds, through the scene's camera model, against
    its true outline: the largest and the mean distance [mm]."""
    placed = scene.parts[0]
    found = find_parts(image)[0]
    top = placed.position_m[2] + placed.part.thickness_m
    seen = scene.camera.model().silhouette_to_part(found.outer, top, placed.part.thickness_m)
    c, s = np.cos(placed.yaw_rad), np.sin(placed.yaw_rad)
    true = placed.part.outline_m @ np.array([[c, s], [-s, c]]) + np.asarray(placed.position_m[:2])
    true = true + q7_m * np.asarray(scene.axis.direction[:2])
    d = polyline_distances(seen[:, :2], np.vstack([true, true[:1]]))
    return float(d.max() * 1e3), float(d.mean() * 1e3)


def test_a_calibrated_lens_is_imaged_with_its_distortion(tmp_path):
    """A calibration 2 % longer in focal length, its centre moved (6, -4) px, k1 = -0.15
    (a wide lens's barrel): the twin's picture through it puts the cover within 0.15 mm
    of where it is (measured 0.050 mm, the mean 0.018); the ideal render, read with the
    same calibration, 4 mm off (what the twin would have told before)."""
    ideal = load_scene(BASE).camera.nominal()
    K = ideal.K.copy()
    K[0, 0] *= 1.02
    K[1, 1] *= 1.02
    K[0, 2] += 6.0
    K[1, 2] -= 4.0
    w, h = ideal.size_px
    (tmp_path / "lens.toml").write_text(
        f"K = {K.tolist()}\ndist = [-0.15, 0.06, 0.001, -0.0008, 0.0]\nsize_px = [{w}, {h}]\n"
    )
    lens = _scene(tmp_path, 'calibration = "lens.toml"\n')
    worst, mean = _seen_off_mm(lens, _picture(lens))
    assert worst < 0.15 and mean < 0.05, (worst, mean)
    flat = _scene(tmp_path, 'calibration = "lens.toml"\nideal = true\narea_edges = false\n')
    assert _seen_off_mm(flat, _picture(flat))[1] > 1.0


def test_light_gain_and_the_belts_texture_as_asked(tmp_path):
    keys = "light_gradient = [0.3, -0.2]\nvignetting = 0.25\ngain = 1.1\nbelt_texture_grey = 4.0\n"
    plain, lit = _scene(tmp_path, ""), None
    before = _picture(plain).astype(float)
    lit = _scene(tmp_path, keys)
    after = _picture(lit).astype(float)
    h, w = before.shape[:2]

    # the light: a corner of the belt against the middle's, as the gradient, the fall-off
    # and the gain say (the texture averaged out over a 60 px patch)
    def ratio(y, x):
        return after[y : y + 60, x : x + 60].mean() / before[y : y + 60, x : x + 60].mean()

    u, v = (30 + 0.5) / w - 0.5, (30 + 0.5) / h - 0.5  # (the patch's middle, a corner)
    corner = 1.1 * (1 + 0.3 * u - 0.2 * v) * (1 - 0.25 * (u * u + v * v) / 0.5)
    assert ratio(0, 0) == pytest.approx(corner, rel=0.03)
    # the texture: the belt's pixels spread by its sigma (the render's belt is flat)
    belt = before[0:60, 600:700, 1]
    assert belt.std() < 0.6
    assert after[0:60, 600:700, 1].std() / ratio(0, 600) == pytest.approx(4.0, rel=0.3)
    # and the vision still places the cover (measured 0.058 mm, the texture alone)
    worst, mean = _seen_off_mm(lit, after.astype(np.uint8))
    assert worst < 0.15 and mean < 0.05, (worst, mean)


def test_the_belts_texture_rides_with_the_belt(tmp_path):
    """The belt moved 20 mm along its axis: the texture's pattern moved with it in the
    picture, not fixed to the camera."""
    scene = _scene(tmp_path, "belt_texture_grey = 6.0\n")
    a = _picture(scene, 0.0)[:, :, 1].astype(float)
    b = _picture(scene, 0.02)[:, :, 1].astype(float)
    cam = scene.camera.model()
    z = scene.parts[0].position_m[2]
    # where a belt point seen at pixel (100, 100) is seen after the 20 mm
    p = cam.pixels_to_plane(np.array([[100.0, 100.0]]), z)[0]
    moved = cam.project(p + 0.02 * np.asarray(scene.axis.direction))[0]
    dx, dy = (int(round(v - 100.0)) for v in moved)
    assert abs(dx) + abs(dy) > 20  # (20 mm is tens of pixels)
    patch = a[80:120, 80:120]
    same = b[80 + dy : 120 + dy, 80 + dx : 120 + dx]
    still = b[80:120, 80:120]
    assert np.corrcoef(patch.ravel(), same.ravel())[0, 1] > 0.8
    assert abs(np.corrcoef(patch.ravel(), still.ravel())[0, 1]) < 0.3


def test_a_ring_lights_highlight_on_the_part(tmp_path):
    """part_highlight = 0.4: the cover brighter by that share where the camera looks
    straight down on its top, by less further off; the vision still places it."""
    plain = _picture(_scene(tmp_path, "")).astype(float)
    lit_scene = _scene(tmp_path, "part_highlight = 0.4\npart_highlight_mm = 30\n")
    lit = _picture(lit_scene)
    cam = lit_scene.camera.model()
    placed = lit_scene.parts[0]
    top = placed.position_m[2] + placed.part.thickness_m
    # the camera's foot on the cover's top, 17 mm from its middle (the scene says), and a
    # point 40 mm further along the same line
    foot = cam.project(np.array([[*cam.p_cell_cam_m[:2], top]]))[0]
    mid = np.asarray(placed.position_m[:2])
    far_xy = cam.p_cell_cam_m[:2] + 40e-3 * (mid - cam.p_cell_cam_m[:2]) / np.linalg.norm(
        mid - cam.p_cell_cam_m[:2]
    )
    far = cam.project(np.array([[*far_xy, top]]))[0]

    def gain(px):  # (the green channel: the part's orange does not saturate it)
        x, y = (int(round(v)) for v in px)
        return (
            lit[y - 2 : y + 3, x - 2 : x + 3, 1].mean()
            / plain[y - 2 : y + 3, x - 2 : x + 3, 1].mean()
        )

    assert gain(foot) == pytest.approx(1.4, abs=0.03)
    d = np.linalg.norm(far_xy - cam.p_cell_cam_m[:2])
    assert gain(far) == pytest.approx(1.0 + 0.4 * np.exp(-0.5 * (d / 0.03) ** 2), abs=0.03)
    worst, mean = _seen_off_mm(lit_scene, lit)
    assert worst < 0.15 and mean < 0.05, (worst, mean)


@pytest.mark.parametrize(
    "keys, key",
    [
        ("ideal = true\n", "area_edges"),  # (the default job's camera mixes edge pixels)
        ("light_gradient = [1.5, 0.0]\n", "light_gradient"),
        ("vignetting = 0.95\n", "vignetting"),
        ("gain = 20.0\n", "gain"),
        ("belt_texture_grey = 80\n", "belt_texture_grey"),
        ("part_highlight = 3\n", "part_highlight"),
    ],
)
def test_the_image_keys_are_checked(tmp_path, keys, key):
    with pytest.raises(DataFileError, match=f"camera.{key}"):
        _scene(tmp_path, keys)
