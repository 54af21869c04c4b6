"""The belt's light, and the image divided by it: where a part's edge is taken.

The light is estimated from the belt alone. Where the parts roughly are comes first,
at a quarter of the resolution (the image over a heavy blur of itself, Otsu's split,
holes filled, grown past the edges' blur); the light is then a blur of the image where
no part is, normalised by the blur of where no part is, at 1/16 scale (light varies
over a quarter of the view, and it is a hundred times faster); twice more it is
estimated without the pixels far off it near the parts (a thin strip or a tooth the
split missed). The image over that light has the belt near 1 everywhere and the part at
its own constant ratio, so one level halfway between them places the edge under any
smooth light.

Only the parts' neighbourhood (``BeltLight.near``: where the rough split saw parts or a
pixel stood off the light, and 16 px round them) is looked at in full resolution; the
light there is the 1/16 estimate bilinearly enlarged, as ``cv2.resize`` would make it
for the whole image.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from vision.gauss import _belt_light, _over_own_blur, blurred, gaussian_kernel
from vision.levels import _median_distance, sorted_median
from vision.pixelwise import _belt_steps, _border_half_clear
from vision.resample import (
    _block_means,
    _clear_blocks,
    _left_out_more,
    _light_of,
    _over_light,
    _quarter_mean,
)

if TYPE_CHECKING:
    from vision.contour_types import ContourSettings

__all__ = ["BeltLight", "belt_light", "ellipse", "flattened", "otsu"]

_OFF_LIGHT = 0.2  # a pixel this far off the belt's light (relative) is not belt
_OFF = np.float32(_OFF_LIGHT)
_NEAR_PX = 64  # how far from the parts a pixel off the light is sought [px]
_LOOK_PX = 16  # how far round them the image is looked at in full [px] (a multiple of 4)
_Q = 4  # the rough look's and the noise sample's step [px]
_S = 16  # the light's [px]
_NOISE_SAMPLES = 8000  # differences the noise's sigma is taken from, at most (1.6 %)


def _area_down(img: np.ndarray, size: tuple[int, int], mask: bool = False) -> np.ndarray:
    """``cv2.resize(img, size, interpolation=cv2.INTER_AREA)`` (``size``: width, height),
    by halvings where the image is a power of two of it: OpenCV's halving has a fast path
    a 4x step lacks (1280 x 960 to a quarter: 0.38 ms, the same pixels, against 0.74 ms;
    the image's own quarter is :func:`_quarter_mean`'s, faster still).
    A uint8 image is halved in float32 and rounded once at the end (rounded at each
    halving it would differ by a grey level here and there, enough to tip a slot at the
    edge of what the image resolves); a ``mask`` (0 or 255, only whether a mean is 0
    wanted, 16x at most) is halved as it is."""
    w, h = size
    k = img.shape[1] // w
    if not (k > 1 and k & (k - 1) == 0 and img.shape[1] == k * w and img.shape[0] == k * h):
        return cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    rounded = img.dtype == np.uint8 and not mask
    if rounded:
        img = img.astype(np.float32)
    while img.shape[1] > w:
        img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return cv2.convertScaleAbs(img) if rounded else img


def otsu(img: np.ndarray) -> tuple[np.ndarray, bool, float]:
    """Otsu's split of a uint8 image: the mask (uint8 0/255) with the part white (the
    border of the view is belt), whether the part is the light side, and the threshold
    (a pixel above it is on the light side)."""
    level, mask = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    light_part = _border_half_clear(mask)  # (at most half the border set)
    return (mask if light_part else cv2.bitwise_not(mask)), light_part, float(level)


def _filled(mask: np.ndarray, grow_px: int, min_area_px: float) -> np.ndarray:
    """The mask's outer shapes of a part's size with their holes filled, grown by
    ``grow_px``."""
    found, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    found = [c for c in found if cv2.contourArea(c) >= min_area_px]
    out = np.zeros_like(mask)
    cv2.drawContours(out, found, -1, 255, thickness=cv2.FILLED)
    if grow_px > 0:
        out = cv2.dilate(out, ellipse(2 * grow_px + 1))
    return out


@functools.lru_cache(maxsize=8)
def ellipse(size: int) -> np.ndarray:
    """OpenCV's elliptic structuring element of ``size`` x ``size`` (made once)."""
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    k.flags.writeable = False
    return k


def _denoised(img: np.ndarray, s: ContourSettings) -> np.ndarray:
    """``img`` blurred by the denoising Gaussian, in place (the same pixels as into a new
    array, without a fresh block of memory to fault in)."""
    if s.denoise_px <= 0:
        return img
    k = 2 * int(math.ceil(2.0 * s.denoise_px)) + 1
    return cv2.GaussianBlur(img, (k, k), s.denoise_px, dst=img)


def _white_noise_left(s: ContourSettings) -> float:
    """:func:`_white_noise_share` of the settings' denoising (worked out once)."""
    return _white_noise_share(s.denoise_px)


@functools.lru_cache(maxsize=8)
def _white_noise_share(denoise_px: float) -> float:
    """The share of white noise's sigma :func:`_denoised` leaves: the 2-D kernel's root
    sum of squares, the 1-D kernel's sum of squares (0.29 for a sigma of 1 px). (The
    noise measured again after the denoising gave the same within 6 % on the benchmark's
    frames, at twice the cost.)"""
    if denoise_px <= 0:
        return 1.0
    k = 2 * int(math.ceil(2.0 * denoise_px)) + 1
    g = cv2.getGaussianKernel(k, denoise_px).ravel()
    return float(np.sum(g * g))


@dataclass(frozen=True)
class BeltLight:
    """The belt's light and where the parts are.

    Attributes:
        small: The light at 1/16 of the image's size (float32).
        shape: The image's (height, width) [px].
        rough: Where the parts roughly are, at a quarter of the size (uint8 0/255: block
            (i, j) holds image pixels 4i..4i+3, 4j..4j+3).
        near: The image's rows and columns (slices, on multiples of 4) round the parts
            and what stood off the light, ``_LOOK_PX`` wider:
            the only place it is looked at in full.
    """

    small: np.ndarray
    shape: tuple[int, int]
    rough: np.ndarray
    near: tuple[slice, slice]

    def over(self, grey: np.ndarray, rows: slice, cols: slice) -> np.ndarray:
        """The uint8 image ``grey`` at ``rows`` and ``cols`` over the light there
        (float32): the light as ``cv2.resize`` enlarges :attr:`small` to the whole image
        where the image is 16 times it (its taps and its fused multiply-adds), else
        bilinear taps of the same places in float32."""
        y0, y1, x0, x1 = _bounds(rows, cols, self.shape)
        whole = (self.small.shape[0] * _S, self.small.shape[1] * _S) == self.shape
        out = np.empty((y1 - y0, x1 - x0), np.float32)
        grey = np.ascontiguousarray(grey)
        _over_light(grey, self.small, y0, x0, out, whole)
        return out


def _bounds(rows: slice, cols: slice, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    y0, y1, _ = rows.indices(shape[0])
    x0, x1, _ = cols.indices(shape[1])
    return y0, y1, x0, x1


def belt_light(grey: np.ndarray, s: ContourSettings) -> BeltLight:
    """The light of the belt in the uint8 image ``grey``, from the belt alone, and where
    the parts roughly are (see the module)."""
    h, w = grey.shape
    hq, wq = h // _Q, w // _Q
    quarter = _quarter_mean(np.ascontiguousarray(grey[: _Q * hq, : _Q * wq]))
    small_grey = _sixteenth(grey, quarter)
    rough, _, _ = otsu(_self_flattened(quarter, small_grey, s, (h, w)))
    # holes filled, grown past the edges' blur (a quarter pixel: 4 px)
    rough = _filled(rough, 1, s.min_area_px / (_Q * _Q))
    small = _light(small_grey, rough, s, (h, w))
    bx, by, bw, bh = cv2.boundingRect(rough)  # (of its set pixels: np.nonzero's 12 times)
    if bw == 0 or bh == 0:
        return BeltLight(small, (h, w), rough, (slice(0, h), slice(0, w)))
    # (sought within _NEAR_PX of the parts: what pulls the light near them is theirs)
    y0 = max(_Q * by - _NEAR_PX, 0)
    x0 = max(_Q * bx - _NEAR_PX, 0)
    y1 = min(_Q * (by + bh) + _NEAR_PX, _Q * hq)
    x1 = min(_Q * (bx + bw) + _NEAR_PX, _Q * wq)
    # judged on the quarter image (each pixel a 4 x 4 block's mean: a denoising as good
    # as the full image's, at a sixteenth of the pixels), block by block: a tooth and the
    # belt between teeth both stand out from a light the teeth pulled their way, where
    # their mean would not
    qy, qx = slice(y0 // _Q, y1 // _Q), slice(x0 // _Q, x1 // _Q)
    # (what stood off the light there, grown a block each way for the edges' blur; and
    # what the light is estimated without: the parts, the blocks off it)
    off = np.zeros((qy.stop - qy.start, qx.stop - qx.start), np.uint8)
    far = np.empty_like(off)
    left_out = rough.copy()
    for _ in range(2):
        # (the light at the quarter image's pixels: the 1/16 light enlarged 4 times)
        hs, ws = small.shape
        if not _left_out_more(
            quarter, small, qy.start, qx.start, hs * 4, ws * 4, far, off, rough, left_out, _OFF
        ):
            break  # (the light the same as the last pass's, or all left out already)
        small = _light(small_grey, left_out, s, (h, w))
    # looked at in full: the parts and what stood off the light, and _LOOK_PX round them
    bx, by, bw, bh = cv2.boundingRect(left_out)
    look = (
        slice(max(_Q * by - _LOOK_PX, 0), min(_Q * (by + bh) + _LOOK_PX, _Q * hq)),
        slice(max(_Q * bx - _LOOK_PX, 0), min(_Q * (bx + bw) + _LOOK_PX, _Q * wq)),
    )
    return BeltLight(small, (h, w), rough, look)


def _self_flattened(
    quarter: np.ndarray, small_grey: np.ndarray, s: ContourSettings, shape: tuple[int, int]
) -> np.ndarray:
    """The quarter-size image (uint8) over its own heavy blur (uint8, 128 where it
    equals the local light), denoised: a gradient divided out well enough to find where
    the parts roughly are (a large part dims its own middle: the holes that leaves are
    filled).
    The blur runs at 1/16 of the image (``small_grey``, :func:`_sixteenth`): as good for
    light varying over a quarter of the view; in float32 (OpenCV's exact uint8 blur of
    that width takes seven times as long), compiled (:mod:`vision.gauss`). The division
    is OpenCV's ``cv2.resize`` of the blur to the quarter's size, ``cv2.divide`` by it
    and ``cv2.convertScaleAbs``'s rounding, in the same call
    (:func:`vision.gauss._over_own_blur`, to the bit, without the enlarged blur)."""
    h, w = shape
    sigma = s.light_blur_frac * max(h, w) / 4.0 / _S
    kernel = gaussian_kernel(max(sigma, 0.5))
    out = _over_own_blur(quarter, np.ascontiguousarray(small_grey, dtype=np.float32), kernel)
    if s.denoise_px > 0:  # (a quarter pixel's mean is already a denoising of 4 px)
        out = cv2.GaussianBlur(out, (3, 3), 0.5)
    return out


def flat_in(grey: np.ndarray, light: BeltLight, s: ContourSettings) -> tuple[np.ndarray, float]:
    """The image over the light in :attr:`BeltLight.near` (float32, the belt near 1),
    denoised where the belt shows noise; and the noise left there (sigma, relative to
    the belt's light)."""
    near = light.near
    flat = light.over(grey, *near)
    # the noise on the belt about the parts (near starts on multiples of 4: its every
    # 4th pixel is one of the rough mask's blocks)
    y0, y1, x0, x1 = _bounds(*near, light.shape)
    belt = light.rough[y0 // _Q : (y1 + _Q - 1) // _Q, x0 // _Q : (x1 + _Q - 1) // _Q] == 0

    n = min((flat.shape[0] + _Q - 1) // _Q, belt.shape[0])
    m = min((flat.shape[1] + _Q - 1) // _Q, belt.shape[1])
    noise = _noise(_belt_steps(flat, belt[:n, :m], _Q, _NOISE_SAMPLES))
    if noise > s.denoise_above:
        flat = _denoised(flat, s)
        noise *= _white_noise_left(s)
    return flat, noise


def flattened(grey: np.ndarray, s: ContourSettings) -> tuple[np.ndarray, float]:
    """The whole image over the belt's light (float32), denoised where the belt shows
    noise; and the noise left (:func:`flat_in` over the whole view)."""
    h, w = grey.shape
    light = dataclasses.replace(belt_light(grey, s), near=(slice(0, h), slice(0, w)))
    return flat_in(grey, light, s)


def _sixteenth(grey: np.ndarray, quarter: np.ndarray) -> np.ndarray:
    """The image at 1/16 of its size (float32, area means): where the light is judged;
    from its ``quarter`` (uint8, :func:`_quarter_mean`) where that holds whole blocks of
    it (its 4 x 4 means, as ``_area_down`` of it as float32 would make them)."""
    h, w = grey.shape
    size = (max(w // _S, 2), max(h // _S, 2))
    if (size[1] * _S, size[0] * _S) == (h, w):
        return _block_means(quarter)
    return _area_down(grey, size).astype(np.float32)


def _light(
    small_grey: np.ndarray, mask: np.ndarray, s: ContourSettings, shape: tuple[int, int]
) -> np.ndarray:
    """The light on the belt, from the belt alone (float32, at 1/16 of the image's
    ``shape``): a blur of the image where no part is, over the blur of where no part is;
    a place with no belt near takes the light of the nearest belt. ``mask``: the parts
    white, at the image's size or smaller; ``small_grey``: :func:`_sixteenth` of it."""
    h, w = shape
    size = (small_grey.shape[1], small_grey.shape[0])
    sigma = max(s.light_blur_frac * max(h, w) / 4.0 / _S, 0.5)
    # a 1/16 pixel is belt where none of the mask's under it is set (an area mean of 0)
    k = mask.shape[1] // size[0]
    if mask.shape == (k * size[1], k * size[0]) and k & (k - 1) == 0:
        light, any_weak, any_belt = _belt_light(
            np.ascontiguousarray(small_grey, dtype=np.float32), mask, k, gaussian_kernel(sigma)
        )
        if any_belt and not any_weak:
            return light
        pure = _clear_blocks(mask, k)
    else:
        pure = (_area_down(mask, size, mask=True) == 0).astype(np.float32)
    small = small_grey * pure
    if float(pure.max()) == 0.0:  # no belt at all in view: no correction
        return np.full(small_grey.shape, max(float(small_grey.mean()), 1.0), np.float32)
    num = blurred(small, sigma)
    den = blurred(pure, sigma)
    light, any_weak = _light_of(num, den)  # (the light at least 1)
    if not any_weak:
        return light
    weak = den < 1e-3  # far from any belt: the blur has nothing; widen until it has
    while np.any(weak):
        sigma *= 2.0
        num2 = blurred(small, sigma)
        den2 = blurred(pure, sigma)
        light[weak] = num2[weak] / np.maximum(den2[weak], 1e-12)
        weak &= den2 < 1e-3
        if sigma > 4 * max(size):
            light[weak] = float(small.sum() / max(pure.sum(), 1.0))
            break
    return np.maximum(light, 1.0).astype(np.float32)


def _noise(d: np.ndarray) -> float:
    """The belt's noise from ``d``, differences of neighbouring belt samples of the image
    over its light (every 4th pixel, at most ``_NOISE_SAMPLES`` of them: as good a sigma,
    and the medians cheaper; :func:`vision.pixelwise._belt_steps`): a robust sigma."""
    if d.size < 16:
        return 0.0
    # (np.median's figures, from one sort: a fifth of its time on float32; the
    # distances' middle merged from the sorted values, not sorted again)
    v = np.sort(d)
    spread = np.float32(_median_distance(v, np.float32(sorted_median(v))))  # (numpy's type)
    return float(1.4826 * spread / math.sqrt(2.0))
