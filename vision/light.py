"""The belt's light, and the image divided by it: where a part's edge is taken.

The light is estimated from the belt alone. Where the parts roughly are comes first
(the image over a heavy blur of itself, Otsu's split, holes filled, grown past the
edges' blur); the light is then a blur of the image where no part is, normalised by
the blur of where no part is, at 1/16 scale (light varies over a quarter of the view,
and it is a hundred times faster); twice more it is estimated without the pixels far off
it (a thin strip or a tooth the split missed). The image over that light has the belt
near 1 everywhere and the part at its own constant ratio, so one level halfway between
them places the edge under any smooth light.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from vision.contours import ContourSettings

__all__ = ["flattened", "otsu"]

_OFF_LIGHT = 0.2  # a pixel this far off the belt's light (relative) is not belt
_NEAR_PX = 64  # how far from the parts a pixel off the light is sought [px]


def otsu(img: np.ndarray) -> tuple[np.ndarray, bool]:
    """Otsu's split of a uint8 image: the mask (uint8 0/255) with the part white (the
    border of the view is belt), and whether the part is the light side."""
    _, mask = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    light_part = bool(np.mean(border > 0) <= 0.5)
    return (mask if light_part else cv2.bitwise_not(mask)), light_part


def _filled(mask: np.ndarray, grow_px: int, s: ContourSettings) -> np.ndarray:
    """The mask's outer shapes of a part's size (after an opening: no specks) with their
    holes filled, grown by ``grow_px``."""
    if s.morph_px > 1:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (s.morph_px, s.morph_px))
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, k)
    found, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    found = [c for c in found if cv2.contourArea(c) >= s.min_area_px]
    out = np.zeros_like(mask)
    cv2.drawContours(out, found, -1, 255, thickness=cv2.FILLED)
    if grow_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow_px + 1, 2 * grow_px + 1))
        out = cv2.dilate(out, k)
    return out


def _denoised(img: np.ndarray, s: ContourSettings) -> np.ndarray:
    if s.denoise_px <= 0:
        return img
    k = 2 * int(math.ceil(2.0 * s.denoise_px)) + 1
    return cv2.GaussianBlur(img, (k, k), s.denoise_px)


def _flat(grey: np.ndarray, s: ContourSettings) -> tuple[np.ndarray, np.ndarray]:
    """The image over the belt's light (float32, the belt near 1), and where the parts
    roughly are (uint8 0/255). Two passes: where the parts roughly are
    (:func:`_self_flattened`, Otsu's split, holes filled, grown past the edges' blur),
    then the light from the belt outside them; and twice more without what is far off
    that light (a thin strip or a tooth the split missed)."""
    rough, _ = otsu(_self_flattened(grey, s))
    not_belt = _filled(rough, 4, s)
    small_grey = _sixteenth(grey)
    light = _light(grey, small_grey, not_belt, s)
    # (sought within _NEAR_PX of the parts: what pulls the light near them is theirs)
    ys, xs = np.nonzero(not_belt[::4, ::4])
    if len(ys):
        h, w = grey.shape
        y0, y1 = max(4 * ys.min() - _NEAR_PX, 0), min(4 * ys.max() + _NEAR_PX, h)
        x0, x1 = max(4 * xs.min() - _NEAR_PX, 0), min(4 * xs.max() + _NEAR_PX, w)
        near = (slice(y0, y1), slice(x0, x1))
        smooth = _denoised(grey[near].astype(np.float32), s)
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9))
        off = np.zeros_like(not_belt)
        for _ in range(2):
            # judged pixel by pixel: a tooth and the belt between teeth both stand out
            # from a light the teeth pulled their way, where their mean would not
            far = (np.abs(smooth / light[near] - 1.0) > _OFF_LIGHT).astype(np.uint8) * 255
            off[near] = cv2.dilate(cv2.morphologyEx(far, cv2.MORPH_OPEN, k), grow)
            light = _light(grey, small_grey, cv2.bitwise_or(not_belt, off), s)
    return grey.astype(np.float32) / light, not_belt


def _self_flattened(grey: np.ndarray, s: ContourSettings) -> np.ndarray:
    """The image over its own heavy blur (uint8, 128 where it equals the local light),
    denoised: a gradient divided out well enough to find where the parts roughly are
    (a large part dims its own middle: the holes that leaves are filled). The blur runs
    on a 1/16 image: as good for light varying over a quarter of the view."""
    h, w = grey.shape
    small = cv2.resize(grey, (max(w // 16, 2), max(h // 16, 2)), interpolation=cv2.INTER_AREA)
    sigma = s.light_blur_frac * max(h, w) / 4.0 / 16.0
    small = cv2.GaussianBlur(small, (0, 0), max(sigma, 0.5))
    light = cv2.resize(cv2.max(small, 1), (w, h), interpolation=cv2.INTER_LINEAR)
    return _denoised(cv2.divide(grey, light, scale=128.0), s)


def flattened(grey: np.ndarray, s: ContourSettings) -> tuple[np.ndarray, float]:
    """:func:`_flat`, denoised where the belt shows noise; and the noise left (sigma,
    relative to the belt's light)."""
    flat, not_belt = _flat(grey, s)
    if _noise(flat, not_belt) > s.denoise_above:
        flat = _denoised(flat, s)
    return flat, _noise(flat, not_belt)


def _sixteenth(grey: np.ndarray) -> np.ndarray:
    """The image at 1/16 of its size (float32, area means): where the light is judged."""
    h, w = grey.shape
    size = (max(w // 16, 2), max(h // 16, 2))
    return cv2.resize(grey, size, interpolation=cv2.INTER_AREA).astype(np.float32)


def _light(
    grey: np.ndarray, small_grey: np.ndarray, mask: np.ndarray, s: ContourSettings
) -> np.ndarray:
    """The light on the belt, from the belt alone (float32, the image's size): a blur of
    the image where no part is, over the blur of where no part is (at 1/16 scale: light
    varies over a quarter of the view, and it is a hundred times faster); a place with no
    belt near takes the light of the nearest belt. ``mask``: the parts white, at the
    image's size or smaller; ``small_grey``: :func:`_sixteenth` of the image."""
    h, w = grey.shape
    size = (max(w // 16, 2), max(h // 16, 2))
    belt = cv2.resize((mask == 0).astype(np.float32), size, interpolation=cv2.INTER_AREA)
    pure = (belt > 0.999).astype(np.float32)
    small = small_grey * pure
    sigma = max(s.light_blur_frac * max(h, w) / 4.0 / 16.0, 0.5)
    num = cv2.GaussianBlur(small, (0, 0), sigma)
    den = cv2.GaussianBlur(pure, (0, 0), sigma)
    if float(pure.max()) == 0.0:  # no belt at all in view: no correction
        return np.full((h, w), max(float(grey.mean()), 1.0), np.float32)
    light = num / np.maximum(den, 1e-6)
    weak = den < 1e-3  # far from any belt: the blur has nothing; widen until it has
    while np.any(weak):
        sigma *= 2.0
        num2 = cv2.GaussianBlur(small, (0, 0), sigma)
        den2 = cv2.GaussianBlur(pure, (0, 0), sigma)
        light[weak] = num2[weak] / np.maximum(den2[weak], 1e-12)
        weak &= den2 < 1e-3
        if sigma > 4 * max(size):
            light[weak] = float(small.sum() / max(pure.sum(), 1.0))
            break
    light = np.maximum(light, 1.0)
    return cv2.resize(light, (w, h), interpolation=cv2.INTER_LINEAR)


def _noise(flat: np.ndarray, mask: np.ndarray) -> float:
    """The belt's noise in ``flat`` (the belt near 1): a robust sigma of the difference
    of neighbouring pixels on a sample of the belt."""
    sub = flat[::4, ::4]
    belt = mask[::4, ::4] == 0
    d = (sub[:, 1:] - sub[:, :-1])[belt[:, 1:] & belt[:, :-1]]
    if d.size < 16:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(2.0))
