"""Part contours from a camera image (OpenCV).

The steps: grey conversion; the light's unevenness divided out (the image over a heavy
blur of itself, so a gradient across the belt does not move the threshold); denoising;
the polarity decided from the image (a light part on a dark belt or the reverse: the
border of the view is belt); Otsu's threshold; an opening and a closing; the outer
contours; the parts chosen by area and solidity; each contour point moved to the
sub-pixel crossing of the threshold along the edge normal.

Coordinates are pixels, x to the right and y down, with (0, 0) the centre of the top-left
pixel (OpenCV's convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from control.errors import TwincellError

__all__ = [
    "ContourSettings",
    "NoPartError",
    "PartCutError",
    "VisionError",
    "find_part_contours",
    "part_mask",
]


class VisionError(TwincellError):
    """An image cannot be turned into part contours."""


class NoPartError(VisionError):
    """No part is in view (nothing passes the area and shape tests)."""


class PartCutError(VisionError):
    """A part touches the border of the image: its contour would be cut there.

    Attributes:
        bbox: The part's bounding box (x, y, width, height) [px].
    """

    def __init__(self, bbox: tuple[int, int, int, int]) -> None:
        super().__init__(
            f"a part touches the image border (box x={bbox[0]} y={bbox[1]} w={bbox[2]} "
            f"h={bbox[3]} px); move it fully into view"
        )
        self.bbox = bbox


@dataclass(frozen=True)
class ContourSettings:
    """Tuning of :func:`find_part_contours`.

    Attributes:
        min_area_px: Smallest part area [px^2]; smaller blobs are noise.
        min_solidity: Smallest area over convex-hull area; lower is clutter, not a part.
        light_blur_frac: Size of the blur that estimates the light, as a fraction of the
            image's larger side.
        denoise_px: Gaussian sigma of the denoising [px].
        morph_px: Size of the opening and closing of each part's mask [px] (specks,
            pinholes and ragged edges), 0 for none.
    """

    min_area_px: float = 400.0
    min_solidity: float = 0.5
    light_blur_frac: float = 0.25
    denoise_px: float = 1.0
    morph_px: int = 3


def _grey(image: object) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise VisionError(f"expected an image array (grey or BGR), got {type(image).__name__}")
    if image.size == 0 or image.ndim not in (2, 3):
        raise VisionError(f"expected an image of shape (H, W) or (H, W, 3), got {image.shape}")
    if image.ndim == 3:
        if image.shape[2] == 4:
            image = image[:, :, :3]
        if image.shape[2] != 3:
            raise VisionError(f"expected 1, 3 or 4 channels, got shape {image.shape}")
    if image.dtype != np.uint8:
        if not np.issubdtype(image.dtype, np.number) or not np.all(np.isfinite(image)):
            raise VisionError(f"expected finite pixel values, got dtype {image.dtype}")
        top = float(image.max()) if image.size else 1.0
        scale = 255.0 if top <= 1.0 else 255.0 / max(top, 1e-12)
        image = np.clip(image * scale, 0, 255).astype(np.uint8)
    if min(image.shape[:2]) < 16:
        raise VisionError(f"the image is too small ({image.shape[1]} x {image.shape[0]} px)")
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def _flattened(grey: np.ndarray, s: ContourSettings) -> np.ndarray:
    """The image over its own heavy blur (uint8, 128 where it equals the local light):
    the light's gradient divided out, then denoised. The blur that estimates the light
    runs on a 1/16 image: as good for light varying over a quarter of the view, and a
    hundred times faster."""
    h, w = grey.shape
    small = cv2.resize(grey, (max(w // 16, 2), max(h // 16, 2)), interpolation=cv2.INTER_AREA)
    sigma = s.light_blur_frac * max(h, w) / 4.0 / 16.0
    small = cv2.GaussianBlur(small, (0, 0), max(sigma, 0.5))
    light = cv2.resize(cv2.max(small, 1), (w, h), interpolation=cv2.INTER_LINEAR)
    flat = cv2.divide(grey, light, scale=128.0)
    if s.denoise_px > 0:
        k = 2 * int(math.ceil(2.0 * s.denoise_px)) + 1
        flat = cv2.GaussianBlur(flat, (k, k), s.denoise_px)
    return flat


def part_mask(
    image: np.ndarray, settings: ContourSettings | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """The binary part mask (uint8 0/255, the part white), the flattened image (uint8,
    the part above the threshold) and the threshold."""
    s = settings or ContourSettings()
    flat = _flattened(_grey(image), s)
    level, mask = cv2.threshold(flat, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    level = float(level) + 0.5  # Otsu's split lies between two grey levels
    # Polarity: the border of the view is belt; the part is what differs from it.
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    if np.mean(border > 0) > 0.5:
        mask = cv2.bitwise_not(mask)
        flat = cv2.bitwise_not(flat)
        level = 255.0 - level
    return mask, flat, level


def _cleaned(mask: np.ndarray, bbox: tuple[int, int, int, int], px: int) -> np.ndarray | None:
    """An opening and a closing of the mask around one part (its box and a margin: a
    tenth of the cost of doing it on the whole image), and the part's outer contour
    found again there, in image pixels."""
    x, y, bw, bh = bbox
    m = px + 2
    h, w = mask.shape
    x0, y0, x1, y1 = max(x - m, 0), max(y - m, 0), min(x + bw + m, w), min(y + bh + m, h)
    crop = mask[y0:y1, x0:x1]
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (px, px))
    crop = cv2.morphologyEx(cv2.morphologyEx(crop, cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    found, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not found:
        return None
    best = max(found, key=cv2.contourArea)
    return best[:, 0, :] + (x0, y0)


def _refine(contour: np.ndarray, flat: np.ndarray, level: float) -> np.ndarray:
    """Move each point along its normal to where the flattened image crosses ``level``."""
    pts = contour.astype(np.float64)
    n = len(pts)
    if n < 5:
        return pts
    tangent = np.roll(pts, -2, axis=0) - np.roll(pts, 2, axis=0)
    norm = np.linalg.norm(tangent, axis=1, keepdims=True)
    tangent = tangent / np.maximum(norm, 1e-9)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    offsets = np.linspace(-2.0, 2.0, 17)
    samples = pts[:, None, :] + offsets[None, :, None] * normal[:, None, :]
    # Sample a float copy of just the part's neighbourhood (bilinear).
    h, w = flat.shape
    x0, y0 = max(int(pts[:, 0].min()) - 4, 0), max(int(pts[:, 1].min()) - 4, 0)
    x1, y1 = min(int(pts[:, 0].max()) + 5, w), min(int(pts[:, 1].max()) + 5, h)
    crop = flat[y0:y1, x0:x1].astype(np.float32)
    mx = (samples[..., 0] - x0).astype(np.float32)
    my = (samples[..., 1] - y0).astype(np.float32)
    vals = cv2.remap(crop, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    above = vals >= level
    out = pts.copy()
    # The crossing nearest the pixel contour, interpolated between the two samples.
    change = above[:, 1:] != above[:, :-1]
    centre = len(offsets) // 2
    idx = np.arange(len(offsets) - 1)
    dist = np.where(change, np.abs(idx + 0.5 - centre), np.inf)
    best = np.argmin(dist, axis=1)
    ok = np.isfinite(dist[np.arange(n), best])
    v0 = vals[np.arange(n), best]
    v1 = vals[np.arange(n), best + 1]
    frac = np.clip((level - v0) / np.where(np.abs(v1 - v0) > 1e-9, v1 - v0, 1.0), 0.0, 1.0)
    step = offsets[1] - offsets[0]
    shift = offsets[best] + frac * step
    out[ok] = pts[ok] + shift[ok, None] * normal[ok]
    return out


def find_part_contours(
    image: np.ndarray, settings: ContourSettings | None = None
) -> list[np.ndarray]:
    """The outer contours of the parts in ``image``, largest part first.

    Args:
        image: A grey (H, W) or BGR (H, W, 3) array, as OpenCV reads it.
        settings: Tuning; the defaults suit a part filling a few percent of the view.

    Returns:
        One (N, 2) float array of (x, y) pixel coordinates per part, ordered so that
        its shoelace area in (x, y) is positive, refined to sub-pixel precision.

    Raises:
        VisionError: not an image. NoPartError: no part in view. PartCutError: a part
        touches the image border.
    """
    s = settings or ContourSettings()
    mask, flat, level = part_mask(image, s)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    h, w = mask.shape
    parts = []
    for c in contours:
        area = cv2.contourArea(c)
        if area < s.min_area_px:
            continue
        hull = cv2.contourArea(cv2.convexHull(c))
        if hull <= 0 or area / hull < s.min_solidity:
            continue
        x, y, bw, bh = cv2.boundingRect(c)
        if x <= 0 or y <= 0 or x + bw >= w or y + bh >= h:
            raise PartCutError((x, y, bw, bh))
        pts = c[:, 0, :]
        if s.morph_px > 1:
            pts = _cleaned(mask, (x, y, bw, bh), s.morph_px)
            if pts is None:
                continue
        parts.append((area, pts))
    if not parts:
        raise NoPartError(
            "no part in view: nothing differs from the belt by more than noise "
            f"(smallest part area {s.min_area_px:.0f} px^2)"
        )
    parts.sort(key=lambda p: -p[0])
    out = []
    for _, c in parts:
        refined = _refine(c, flat, level)
        if _signed_area(refined) < 0:  # one orientation for every contour
            refined = refined[::-1]
        out.append(refined)
    return out


def _signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
