"""The compiled samplers of vision.resample against OpenCV itself, to the bit: the vision
replaces OpenCV's calls with them only because they give the same numbers (a new OpenCV
that computes otherwise fails here, not as an edge moved somewhere)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vision.resample import _bilinear, _over_light, _quarter_mean


def _remap_points(src: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    return np.array(
        [_bilinear(src, np.float32(x), np.float32(y)) for x, y in zip(xs, ys, strict=True)]
    )


def test_a_sample_is_cv2_remaps_inside_and_past_the_border():
    rng = np.random.default_rng(3)
    src = (rng.random((40, 56)) * 3.0).astype(np.float32)
    xs = (rng.random(4000) * 66.0 - 5.0).astype(np.float32)  # (5 px past each border)
    ys = (rng.random(4000) * 50.0 - 5.0).astype(np.float32)
    want = cv2.remap(
        src, xs[None, :], ys[None, :], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )[0]
    got = _remap_points(src, xs, ys)
    assert np.array_equal(got, want), int(np.count_nonzero(got != want))
    # (and a plain lerp, a * (1 - t) + b * t, is not it: the check can tell)
    x0 = np.floor(xs).astype(int).clip(0, 54)
    y0 = np.floor(ys).astype(int).clip(0, 38)
    tx, ty = xs - np.floor(xs), ys - np.floor(ys)
    top = src[y0, x0] * (1 - tx) + src[y0, x0 + 1] * tx
    bottom = src[y0 + 1, x0] * (1 - tx) + src[y0 + 1, x0 + 1] * tx
    plain = (top * (1 - ty) + bottom * ty).astype(np.float32)
    inside = (xs > 0) & (xs < 55) & (ys > 0) & (ys < 39)
    assert not np.array_equal(plain[inside], want[inside])


@pytest.mark.parametrize("y0, x0, h, w", [(0, 0, 96, 128), (21, 37, 50, 70), (40, 80, 56, 48)])
def test_the_image_over_the_light_is_cv2_resizes_light_divided_out(y0, x0, h, w):
    rng = np.random.default_rng(4)
    small = (rng.random((6, 8)) * 120.0 + 40.0).astype(np.float32)
    grey = rng.integers(0, 256, (96, 128), dtype=np.uint8)
    out = np.empty((h, w), np.float32)
    _over_light(grey, small, y0, x0, out, True)
    light = cv2.resize(small, (128, 96), interpolation=cv2.INTER_LINEAR)
    want = grey[y0 : y0 + h, x0 : x0 + w].astype(np.float32) / light[y0 : y0 + h, x0 : x0 + w]
    assert np.array_equal(out, want), int(np.count_nonzero(out != want))


def test_the_quarter_mean_is_cv2_resizes_area_mean():
    rng = np.random.default_rng(5)
    grey = rng.integers(0, 256, (96, 128), dtype=np.uint8)
    grey[10:30, 20:60] = 8  # (flat patches: ties of the rounding, 0.5 each)
    grey[40:44, 40:44] = [[0, 1, 0, 1]] * 4
    want = cv2.resize(grey, (32, 24), interpolation=cv2.INTER_AREA)
    assert np.array_equal(_quarter_mean(grey), want)
