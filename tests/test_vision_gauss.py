"""The light's compiled Gaussian blur against OpenCV's: within a few tens of float32 ulps
(OpenCV hands it to IPP, whose sums of up to 161 taps run in their own order, so not to
the bit), on the sizes the light is judged at, odd ones, and images narrower than the
kernel; and the light's one call against its steps."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vision.gauss import _belt_light, blurred, gaussian_kernel
from vision.resample import _clear_blocks, _light_of


@pytest.mark.parametrize("shape", [(60, 80), (59, 79), (45, 60), (7, 9), (1, 5), (5, 1), (2, 2)])
def test_the_blur_is_opencvs_within_a_few_ulps(shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    img = rng.uniform(0.0, 255.0, shape).astype(np.float32)
    img[0, 0] = 0.0  # (a dark corner: its reflection is the border's test)
    for sigma in (0.5, 1.3, 5.0, 20.0):
        want = cv2.GaussianBlur(img, (0, 0), sigma)
        got = blurred(img, sigma)
        assert got.dtype == np.float32 and got.shape == want.shape
        ulps = np.abs(got - want) / np.spacing(np.abs(want))
        assert ulps.max() <= 32, sigma
    # a ramp across the image: reflected about the edge pixel (OpenCV's default), not
    # repeated past it (which would bend the blurred ramp's ends the other way)
    ramp = np.tile(np.arange(30, dtype=np.float32) * 3.0, (20, 1))
    want = cv2.GaussianBlur(ramp, (0, 0), 3.0)
    assert np.abs(blurred(ramp, 3.0) - want).max() < 1e-4
    repeated = cv2.GaussianBlur(ramp, (0, 0), 3.0, borderType=cv2.BORDER_REPLICATE)
    assert np.abs(want - repeated).max() > 1.0


def test_the_kernel_is_opencvs_and_a_bad_sigma_is_refused():
    for sigma in (0.5, 1.0, 2.6, 5.0):
        k = gaussian_kernel(sigma)
        size = int(round(sigma * 8 + 1)) | 1
        assert np.array_equal(k, cv2.getGaussianKernel(size, sigma, cv2.CV_32F).ravel())
    with pytest.raises(ValueError, match="positive sigma"):
        gaussian_kernel(0.0)


def test_the_lights_one_call_is_its_steps():
    # the belt's 1/16 pixels, the image there blurred over the blur of where it is: the
    # same float32 numbers as the steps one by one; a mask with no belt, and one leaving
    # places with no belt near (weak)
    rng = np.random.default_rng(4)
    small_grey = rng.uniform(20.0, 240.0, (60, 80)).astype(np.float32)
    k = gaussian_kernel(5.0)
    for mask, weak, belt in [
        ((rng.random((240, 320)) > 0.97).astype(np.uint8) * 255, False, True),
        (np.full((240, 320), 255, np.uint8), True, False),  # (no belt: every place weak)
        (np.pad(np.full((240, 200), 255, np.uint8), ((0, 0), (0, 120))), True, True),
    ]:
        light, any_weak, any_belt = _belt_light(small_grey, mask, 4, k)
        pure = _clear_blocks(mask, 4)
        want, want_weak = _light_of(blurred(small_grey * pure, 5.0), blurred(pure, 5.0))
        assert (any_weak, any_belt) == (want_weak, bool(pure.max() > 0)) == (weak, belt)
        assert np.array_equal(light, want)
