"""The Gaussian blurs of the belt's light, compiled.

The light is judged at 1/16 of the image (80 x 60 px for a 1280 x 960 frame) under a
blur of a fifth of that width, a kernel of 41 taps (:mod:`vision.light`). OpenCV hands
such a blur to IPP, whose set-up on an image this small costs more than the sums; here
it is two passes of the same kernel (``cv2.getGaussianKernel``'s, in float32) with the
same border (reflected about the edge pixel, OpenCV's default), each pass one long loop
the compiler vectorises.

Not to the bit: IPP's sums run in an order of their own, so the result is within a few
float32 ulps of ``cv2.GaussianBlur``'s (tests/test_vision_resample.py bounds it), and
the light is an estimate far coarser than that.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np
from numba import njit, types

from vision.resample import _clear_blocks, _light_of, _over_light

__all__ = ["blurred", "gaussian_kernel"]

_F4 = types.Array(types.float32, 2, "C", readonly=True)
_F4V = types.Array(types.float32, 1, "C", readonly=True)
_F4M = types.Array(types.float32, 2, "C")


@functools.lru_cache(maxsize=32)
def gaussian_kernel(sigma: float) -> np.ndarray:
    """The kernel ``cv2.GaussianBlur(img, (0, 0), sigma)`` blurs a float image with:
    ``cv2.getGaussianKernel`` (float32) of its size, 8 sigma + 1 rounded to odd."""
    if not sigma > 0:
        raise ValueError(f"expected a positive sigma [px], got {sigma}")
    size = int(round(sigma * 8.0 + 1.0)) | 1
    k = cv2.getGaussianKernel(size, sigma, cv2.CV_32F).ravel()
    k.flags.writeable = False
    return k


def blurred(img: np.ndarray, sigma: float) -> np.ndarray:
    """``img`` (2-D) under the Gaussian of ``sigma`` [px], float32: ``cv2.GaussianBlur(img,
    (0, 0), sigma)`` within a few ulps (see the module)."""
    return _blurred(np.ascontiguousarray(img, dtype=np.float32), gaussian_kernel(float(sigma)))


@njit(types.int64(types.int64, types.int64), cache=True)
def _reflected(p, n):  # pragma: no cover - compiled
    """Index ``p`` reflected into 0..n-1 about the edge pixels (OpenCV's BORDER_REFLECT_101,
    as often as a kernel wider than the image needs)."""
    if n == 1:
        return 0
    while p < 0 or p >= n:
        p = -p if p < 0 else 2 * n - 2 - p
    return p


@njit(
    types.void(_F4V, types.int64, _F4V, types.int64, types.Array(types.float32, 1, "C")), cache=True
)
def _pass(src, stride, k, n, out):  # pragma: no cover - compiled
    """``out[i]`` = the sum over j of ``k[j] src[i + j stride]``, i < n, for the symmetric
    kernel ``k``: the centre tap, then each pair of taps (their samples added first)."""
    r = k.size // 2
    centre = src[r * stride : r * stride + n]
    c = k[r]
    for i in range(n):
        out[i] = c * centre[i]
    for j in range(r):
        kj = k[j]
        a = src[j * stride : j * stride + n]
        b = src[(2 * r - j) * stride : (2 * r - j) * stride + n]
        for i in range(n):
            out[i] += kj * (a[i] + b[i])


@njit(_F4M(_F4, types.int64), cache=True)
def _turned(src, r):  # pragma: no cover - compiled
    """``src`` turned, its columns reflected ``r`` past each side: row i of the answer is
    column i - r of ``src`` (reflected), so a pass down the rows of the answer is one
    along the rows of ``src``."""
    h, w = src.shape
    out = np.empty((w + 2 * r, h), np.float32)
    for i in range(w + 2 * r):
        c = _reflected(i - r, w)
        for y in range(h):
            out[i, y] = src[y, c]
    return out


@njit(_F4M(_F4, _F4V), cache=True)
def _blurred(img, k):  # pragma: no cover - compiled
    """:func:`blurred` with the kernel ``k``: along the rows (the image turned, its
    columns reflected past the sides), then down the columns (turned back, its rows
    reflected past the top and bottom), each pass over the whole image at once."""
    h, w = img.shape
    r = k.size // 2
    along = np.empty((w, h), np.float32)
    _pass(_turned(img, r).ravel(), h, k, w * h, along.ravel())
    out = np.empty((h, w), np.float32)
    _pass(_turned(along, r).ravel(), w, k, w * h, out.ravel())
    return out


@njit(
    types.Tuple((_F4M, types.boolean, types.boolean))(
        _F4, types.Array(types.uint8, 2, "C", readonly=True), types.int64, _F4V
    ),
    cache=True,
)
def _belt_light(small_grey, mask, block, k):  # pragma: no cover - compiled
    """The light from the belt alone (:func:`vision.light._light`'s steps in one call): the
    1/16 pixels with no pixel of ``mask`` set in their ``block`` x ``block`` block
    (:func:`vision.resample._clear_blocks`), the image there blurred over the blur of
    where it is, at least 1 (:func:`vision.resample._light_of`); whether any place found
    no belt near, and whether there is belt at all."""
    pure = _clear_blocks(mask, block)
    small = small_grey * pure
    light, any_weak = _light_of(_blurred(small, k), _blurred(pure, k))
    return light, any_weak, pure.max() > 0.0


@njit(
    types.Array(types.uint8, 2, "C")(types.Array(types.uint8, 2, "C", readonly=True), _F4, _F4V),
    cache=True,
)
def _over_own_blur(quarter, small_grey, k):  # pragma: no cover - compiled
    """The uint8 ``quarter`` over ``small_grey`` blurred by ``k`` (at least 1), enlarged
    to it as ``cv2.resize`` would (:func:`vision.resample._over_light`), times 128, rounded
    half to even and saturated: ``cv2.convertScaleAbs(ratio, alpha=128)``'s steps (the
    ratio is never negative, and times 128 exact)."""
    small = np.maximum(_blurred(small_grey, k), np.float32(1.0))
    hq, wq = quarter.shape
    ratio = np.empty((hq, wq), np.float32)
    _over_light(quarter, small, 0, 0, ratio, True)
    out = np.empty((hq, wq), np.uint8)
    top = np.float32(255.0)
    for i in range(hq):
        row, o = ratio[i], out[i]
        for j in range(wq):
            o[j] = np.uint8(min(np.rint(row[j] * np.float32(128.0)), top))
    return out
