"""Seen parts against their drawings (inspection/): the registration finds the pose a
contour was placed at, from any start, for parts with and without symmetry; the profile
deviation is signed (outward positive) and finds notches, tabs and a part too large; the
verdict follows the tolerance. The default job's drawings, seeded random poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drawings import read_dxf
from inspection import DrawingSamples, inspect, placed, register
from scenes import SCENES_DIR

COVER = read_dxf(SCENES_DIR / "parts" / "cover.dxf")
LPLATE = read_dxf(SCENES_DIR / "parts" / "lplate.dxf")


def _seen(drawing, step_m: float = 0.4e-3) -> np.ndarray:
    """The drawing's outline resampled every ``step_m``, as a camera's contour would be."""
    return DrawingSamples(drawing.outline_m, step_m).points


def _notched(ring: np.ndarray, at: np.ndarray, width_m: float, depth_m: float) -> np.ndarray:
    """``ring`` with the points within ``width_m / 2`` of ``at`` (on an edge along x, the
    part above it) pushed in by ``depth_m``: a notch (negative: a tab)."""
    out = ring.copy()
    near = np.hypot(*(ring - at).T) <= 0.5 * width_m
    out[near, 1] += depth_m
    return out


@pytest.mark.parametrize("drawing", [COVER, LPLATE], ids=["cover", "lplate"])
def test_registration_finds_the_pose_from_anywhere(drawing):
    rng = np.random.default_rng(0)
    ds = DrawingSamples(drawing.outline_m)
    ring = _seen(drawing)
    for _ in range(12):
        x, y, yaw = rng.uniform(-0.3, 0.3), rng.uniform(0.2, 0.5), rng.uniform(-math.pi, math.pi)
        seen = placed(ring, x, y, yaw) + rng.normal(0.0, 20e-6, ring.shape)
        reg = register(seen, ds, prior_yaw_rad=yaw)
        assert reg.residual_m < 30e-6
        # the placed drawing lies on the seen contour (a symmetric part: whichever turn)
        back = placed(drawing.outline_m, reg.x_m, reg.y_m, reg.yaw_rad)
        truth = placed(drawing.outline_m, x, y, yaw)
        assert np.abs(back - truth).max() < 50e-6
        assert math.remainder(reg.yaw_rad - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)


def test_a_symmetric_part_takes_the_turn_nearest_where_it_was_meant_to_lie():
    """The cover, 117 x 115 mm, fits nearly as well half a turn round: the pose the
    registration gives is the one nearest the prior."""
    ds = DrawingSamples(COVER.outline_m)
    seen = placed(_seen(COVER), 0.1, 0.3, 0.4)
    for prior, expect in ((0.4, 0.4), (0.4 + math.pi, 0.4 + math.pi)):
        reg = register(seen, ds, prior_yaw_rad=prior)
        assert math.remainder(reg.yaw_rad - expect, 2 * math.pi) == pytest.approx(0.0, abs=0.02)


def test_the_right_part_passes_and_its_deviation_is_the_noise():
    rng = np.random.default_rng(1)
    ds = DrawingSamples(COVER.outline_m)
    seen = placed(_seen(COVER), -0.167, 0.369, 2.6)
    seen = seen + rng.normal(0.0, 30e-6, seen.shape)
    got = inspect(seen, ds, 1.0e-3, located=(-0.167, 0.369, 2.6))
    assert got.ok and got.verdict == "pass"
    assert abs(got.max_m) < 0.15e-3 and got.rms_m < 50e-6
    assert got.residual_m < 40e-6
    assert (got.x_m, got.y_m) == pytest.approx((-0.167, 0.369), abs=20e-6)
    # the cover fits half a turn round too: the pose given is the one the scene meant
    assert math.remainder(got.yaw_rad - 2.6, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)


def test_a_part_two_percent_larger_is_outside_everywhere():
    ds = DrawingSamples(COVER.outline_m)
    seen = placed(_seen(COVER) * 1.02, -0.1, 0.35, 0.3)
    got = inspect(seen, ds, 1.0e-3, located=(-0.1, 0.35, 0.3))
    assert not got.ok
    # 2 % of 117 x 115 mm: each side 1.15 to 1.17 mm out (the corners further)
    assert got.max_m > 1.1e-3
    on_drawing = got.deviation.dev_m[got.deviation.of_drawing]
    assert np.all(on_drawing > 0.9e-3)


def test_a_notch_is_found_where_it_is_and_named():
    ds = DrawingSamples(LPLATE.outline_m)
    ring = _seen(LPLATE)
    at = np.array([0.02, -0.045])  # on the long bottom edge
    seen = placed(_notched(ring, at, 3e-3, 1e-3), 0.05, 0.4, -0.7)
    got = inspect(
        seen,
        ds,
        1.0e-3,
        located=(0.05, 0.4, -0.7),
        entity_of_vertex=[LPLATE.entity_names[i] for i in LPLATE.outline_entities],
    )
    assert not got.ok and got.max_m == pytest.approx(-1e-3, abs=0.1e-3)
    assert np.hypot(*(np.array(got.at_xy_m) - at)) < 2e-3
    assert got.at_entity.startswith("LWPOLYLINE #")
    assert got.where().startswith("-0.9") and "mm along the drawing" in got.where()
    # a tab (material out) is as plain: positive
    tab = placed(_notched(ring, at, 3e-3, -1e-3), 0.05, 0.4, -0.7)
    got = inspect(tab, ds, 1.0e-3, located=(0.05, 0.4, -0.7))
    assert not got.ok and got.max_m == pytest.approx(1e-3, abs=0.1e-3)


def test_a_mirrored_part_does_not_fit_its_drawing():
    ds = DrawingSamples(LPLATE.outline_m)
    mirrored = _seen(LPLATE) * np.array([-1.0, 1.0])
    got = inspect(placed(mirrored[::-1], 0.0, 0.4, 0.2), ds, 1.0e-3)
    assert not got.ok and abs(got.max_m) > 5e-3


def test_located_judges_where_the_part_was_put():
    """Located, a part 1 mm off its fixture's place fails a 1 mm zone; best-fitted, it
    passes."""
    ds = DrawingSamples(LPLATE.outline_m)
    seen = placed(_seen(LPLATE), 0.101, 0.4, 0.0)
    assert not inspect(seen, ds, 1.0e-3, "located", (0.1, 0.4, 0.0)).ok
    assert inspect(seen, ds, 1.0e-3, "best_fit", (0.1, 0.4, 0.0)).ok
