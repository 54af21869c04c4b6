"""The compiled samplers of vision.resample against OpenCV itself, to the bit: the vision
replaces OpenCV's calls with them only because they give the same numbers (a new OpenCV
that computes otherwise fails here, not as an edge moved somewhere)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vision.contour_types import ContourSettings
from vision.gauss import blurred
from vision.light import _area_down, _self_flattened
from vision.resample import (
    _bilinear,
    _block_means,
    _clear_blocks,
    _far_from_light,
    _left_out_more,
    _light_of,
    _over_light,
    _quarter_mean,
)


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


def _numpy_taps(at: np.ndarray, n_src: int, n_dst: int):
    f = (at + 0.5) * (n_src / n_dst) - 0.5
    i0 = np.floor(f).astype(np.intp)
    t = (f - i0).astype(np.float32)
    low, high = i0 < 0, i0 >= n_src - 1
    i0[low], t[low] = 0, 0.0
    i0[high], t[high] = n_src - 1, 0.0
    return i0, np.minimum(i0 + 1, n_src - 1), t


def test_the_far_off_test_is_numpys_against_the_light_enlarged_by_its_taps():
    rng = np.random.default_rng(6)
    small = (rng.random((6, 8)) * 100.0 + 50.0).astype(np.float32)
    quarter = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    y0, x0, h, w = 3, 5, 17, 22
    out = np.empty((h, w), np.uint8)
    _far_from_light(quarter, small, y0, x0, 24, 32, out, np.float32(0.2))
    iy0, iy1, ty = _numpy_taps(np.arange(y0, y0 + h), 6, 24)
    ix0, ix1, tx = _numpy_taps(np.arange(x0, x0 + w), 8, 32)
    top = small[iy0][:, ix0] * (1.0 - tx) + small[iy0][:, ix1] * tx
    bottom = small[iy1][:, ix0] * (1.0 - tx) + small[iy1][:, ix1] * tx
    light = top * (1.0 - ty)[:, None] + bottom * ty[:, None]
    seen = quarter[y0 : y0 + h, x0 : x0 + w].astype(np.float32)
    want = np.where(np.abs(seen / light - 1) > np.float32(0.2), 255, 0)
    assert np.array_equal(out, want)
    assert 0 < np.count_nonzero(want) < want.size  # (both answers occur)


def test_a_clear_block_is_one_whose_area_mean_is_zero():
    rng = np.random.default_rng(7)
    mask = np.where(rng.random((48, 64)) < 0.01, 255, 0).astype(np.uint8)
    half = cv2.resize(mask, (32, 24), interpolation=cv2.INTER_AREA)  # (the light's halvings)
    want = (cv2.resize(half, (16, 12), interpolation=cv2.INTER_AREA) == 0).astype(np.float32)
    got = _clear_blocks(mask, 4)
    assert np.array_equal(got, want)
    assert 0 < np.count_nonzero(got) < got.size
    for k in (2, 8):  # (the blocks of other sizes: each column's bytes, not one word)
        want = cv2.resize(mask, (64 // k, 48 // k), interpolation=cv2.INTER_AREA) == 0
        assert np.array_equal(_clear_blocks(mask, k), want.astype(np.float32)), k


def test_the_block_means_are_two_area_halvings_of_the_image_as_float():
    rng = np.random.default_rng(8)
    quarter = rng.integers(0, 256, (60, 80), dtype=np.uint8)
    quarter[0:8, 0:8] = 255  # (the largest sums)
    want = _area_down(quarter.astype(np.float32), (20, 15))
    assert want.dtype == np.float32 and np.array_equal(_block_means(quarter), want)


def test_a_re_estimates_look_is_the_far_test_opencvs_dilation_and_an_or():
    # random quarters and rough masks, places of one block to the whole: the blocks off
    # the light grown by cv2.dilate's 3 x 3 square, or'ed with the rough mask, and
    # whether that changed what the light is estimated without
    rng = np.random.default_rng(12)
    small = (rng.random((6, 8)) * 100.0 + 50.0).astype(np.float32)
    grew_seen = set()
    for y0, x0, h, w in [(3, 5, 17, 22), (0, 0, 24, 32), (10, 30, 1, 2), (7, 2, 5, 1)]:
        for _ in range(6):
            quarter = rng.integers(40, 200, (24, 32), dtype=np.uint8)
            rough = np.where(rng.random((24, 32)) > 0.8, 255, 0).astype(np.uint8)
            off = np.where(rng.random((h, w)) > 0.7, 255, 0).astype(np.uint8)
            if rng.random() < 0.3:  # (the place's blocks as the last pass left them)
                far = np.empty((h, w), np.uint8)
                _far_from_light(quarter, small, y0, x0, 24, 32, far, np.float32(0.2))
                off = cv2.dilate(far, np.ones((3, 3), np.uint8))
            left_out = rough.copy()
            left_out[y0 : y0 + h, x0 : x0 + w] |= off
            before = left_out.copy()
            far = np.empty((h, w), np.uint8)
            grew = _left_out_more(
                quarter, small, y0, x0, 24, 32, far, off, rough, left_out, np.float32(0.2)
            )
            want_far = np.empty((h, w), np.uint8)
            _far_from_light(quarter, small, y0, x0, 24, 32, want_far, np.float32(0.2))
            assert np.array_equal(far, want_far)
            assert np.array_equal(off, cv2.dilate(want_far, np.ones((3, 3), np.uint8)))
            whole = np.zeros_like(rough)
            whole[y0 : y0 + h, x0 : x0 + w] = off
            assert np.array_equal(left_out, rough | whole)
            assert grew == (not np.array_equal(left_out, before))
            grew_seen.add(grew)
    assert grew_seen == {True, False}


@pytest.mark.parametrize("shape", [(240, 320), (120, 160), (75, 110)])
def test_the_self_flattening_is_opencvs_resize_divide_and_rounding(shape):
    """The rough look's image over its own blur, one pass, against the OpenCV calls it
    replaced: the blur (vision.gauss's, itself against OpenCV's in test_vision_gauss.py)
    enlarged by cv2.resize, cv2.divide with its scale of 128, and cv2.convertScaleAbs;
    for a quarter the light is 4 times, and one it is not."""
    rng = np.random.default_rng(9)
    hq, wq = shape
    ramp = np.linspace(40.0, 200.0, wq)[None, :] + rng.normal(0.0, 30.0, shape)
    quarter = np.clip(ramp, 0, 255).astype(np.uint8)
    small_grey = cv2.resize(quarter.astype(np.float32), (max(wq // 4, 2), max(hq // 4, 2)))
    s = ContourSettings(denoise_px=0.0)  # (the closing blur is OpenCV's own either way)
    got = _self_flattened(quarter, small_grey, s, (4 * hq, 4 * wq))
    sigma = max(s.light_blur_frac * 4 * max(hq, wq) / 4.0 / 16, 0.5)
    small = blurred(small_grey, sigma)
    light = cv2.resize(np.maximum(small, 1.0), (wq, hq), interpolation=cv2.INTER_LINEAR)
    want = cv2.convertScaleAbs(cv2.divide(quarter.astype(np.float32), light, scale=128.0))
    assert np.array_equal(got, want), int(np.count_nonzero(got != want))


def test_the_light_of_its_two_blurs_is_numpys():
    rng = np.random.default_rng(10)
    num = (rng.random((60, 80)) * 300.0).astype(np.float32)
    den = rng.random((60, 80)).astype(np.float32)
    den[5, 7], num[5, 7] = 0.0, 0.0  # (no belt near: the floor of 1e-6, the light 1)
    den[9, 9] = 2e-7
    light, weak = _light_of(num, den)
    assert np.array_equal(light, np.maximum(num / np.maximum(den, 1e-6), 1.0))
    assert weak  # (places below 1e-3)
    assert not _light_of(num, np.maximum(den, np.float32(1e-3)))[1]


def test_the_far_test_is_opencvs_dilation_and_a_difference_over_a_level():
    # a blurred disc with a slot and a spur, and random masks: whether any pixel away from
    # the belt (the part) stands over the level, as the 7 px ellipse's dilation says
    from vision.contours import _NEAR, _REACH
    from vision.pixelwise import _any_far_above

    rng = np.random.default_rng(5)
    disc = np.zeros((160, 190), np.uint8)
    cv2.circle(disc, (95, 80), 60, 128, -1)
    cv2.rectangle(disc, (90, 30), (92, 120), 64, -1)
    cv2.line(disc, (20, 20), (40, 60), 128, 2)
    images = [cv2.GaussianBlur(disc, (0, 0), 1.5)]
    images += [
        rng.integers(0, 256, (int(rng.integers(3, 90)),) * 2, dtype=np.uint8) for _ in range(30)
    ]
    square, beside = np.ones((9, 9), np.uint8), np.ones((3, 3), np.uint8)
    answers = []
    for grey8 in images:
        for split in (96, 40, 200):
            below = (grey8 < split).astype(np.uint8)
            for side, high, low in (
                (1, cv2.dilate(grey8, square), grey8),
                (0, grey8, cv2.erode(grey8, square)),
            ):
                ring = cv2.dilate(below, beside) if side else cv2.erode(below, beside)
                away = cv2.dilate(below if side else 1 - below, _NEAR)
                for over in (3.0, 16.0, 16.5, 40.0, 200.0, 255.0):
                    want = bool(np.any((away == 0) & (high.astype(int) - low > over)))
                    assert _any_far_above(high, low, below, ring, side, over, _REACH) == want
                    answers.append(want)
    assert 0.2 < np.mean(answers) < 0.8  # (both answers, many times)


def test_the_belts_steps_are_numpys_differences_of_its_samples_in_its_order():
    # the every-4th samples' neighbour differences where both are belt, thinned past a
    # limit: numpy's boolean indexing and slicing, value for value and in order
    from vision.pixelwise import _belt_steps

    rng = np.random.default_rng(9)
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(5, 300, 2))
        img = rng.normal(1.0, 0.05, (h, w)).astype(np.float32)
        sub = img[::4, ::4]
        belt = rng.random((sub.shape[0] + 2, sub.shape[1] + 3)) < rng.uniform(0.05, 1.0)
        n, m = sub.shape
        for most in (8000, 50, 7):
            want = (sub[:, 1:] - sub[:, :-1])[belt[:n, 1:m] & belt[:n, : m - 1]]
            if want.size > most:
                want = want[:: want.size // most]
            assert np.array_equal(_belt_steps(img, belt[:n, :m], 4, most), want)
