"""Part contours from a camera image (OpenCV).

Finding the parts: grey conversion; where they roughly are, at a quarter of the
resolution, and from there on only their neighbourhood in full (:mod:`vision.light`);
the light's unevenness divided out (see below); denoising where the belt shows noise;
the polarity decided from the image (a light part on a dark belt or the reverse: the
border of the neighbourhood is belt); Otsu's threshold; an opening and a closing; the
outer contours; the parts chosen by area and solidity. A part's holes are the iso-lines
inside its edge around belt (:func:`_holes`), placed as its edge is.

Where a part's edge is (morphology finds parts, it never places edges): the light is
estimated from the belt alone (a blur of the image where no part is, normalised by the
belt's share), the image divided by it, lightly denoised where the belt shows noise, and
the edge is the iso-line (:func:`vision.isoline.iso_loops`, marching squares) halfway
between the belt's and the part's own grey levels, at sub-pixel precision; where the
greys either side of the edge are not those two (a darker side face seen beside it, off
the camera's axis) and the image is not a render's hard edges, each point moves along
the edge's normal to halfway between the greys beside it (:func:`_at_local_level`). A gap or slot
narrower than the image resolves leaves a dip inside the part that never reaches the
halfway level: it is reported (:class:`NarrowFeatureWarning`, naming where; a tab too
thin, likewise), not hidden.

Coordinates are pixels, x to the right and y down, with (0, 0) the centre of the top-left
pixel (OpenCV's convention).
"""

from __future__ import annotations

import warnings

import cv2
import numpy as np

from vision.contour_types import (
    ContourSettings,
    NarrowFeatureWarning,
    NoPartError,
    PartContour,
    PartCutError,
    VisionError,
)
from vision.isoline import begun_at_top, iso_loops, path_length
from vision.levels import _two_levels
from vision.light import belt_light, ellipse, flat_in, flattened, otsu
from vision.pixelwise import _any_far_above, _edge_pixels, _scaled8
from vision.refine import (
    _holes,
    _local_passes,
)

__all__ = [
    "ContourSettings",
    "NarrowFeatureWarning",
    "NoPartError",
    "PartContour",
    "PartCutError",
    "VisionError",
    "find_part_contours",
    "find_parts",
    "part_mask",
]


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


def part_mask(
    image: np.ndarray, settings: ContourSettings | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """The binary part mask (uint8 0/255, the part white), the flattened image (float32,
    the belt near 1 and the part above the threshold: a dark part's image is turned
    over, 2 - flat) and the threshold."""
    s = settings or ContourSettings()
    return _mask_of(flattened(_grey(image), s)[0])


def _mask_of(flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Otsu's split of the flattened image: the mask, the image with the part above the
    threshold, the threshold."""
    scaled = _scaled8(flat)
    mask, light_part, level = otsu(scaled)
    level = (level + 0.5) / 128.0
    if not light_part:
        flat, level = 2.0 - flat, 2.0 - level
    return mask, flat, level


_NOISE_STEPS = 7.0  # a gap's dip (a tab's rise) is at least this many noise sigmas


def _edge(
    flat: np.ndarray, bbox: tuple[int, int, int, int], noise: float, s: ContourSettings
) -> tuple[np.ndarray | None, list[np.ndarray], list[tuple[str, float, float]], bool]:
    """The part's outer edge in the box ``bbox`` of ``flat`` (the image over the belt's
    light: the belt near 1, the part above): the iso-line halfway between the belt's
    level around the part and the part's own, in image pixels; and its holes' (the
    iso-lines inside it around belt, :func:`_holes`). Also the places where
    the grey dips inside the part, or rises outside it, and never reaches halfway (a gap
    or a tab too narrow for the image): (kind, x, y [px]) of each; and whether the
    edges are hard (a render's: the iso-line is then a staircase). ``noise``: the belt's
    noise left in ``flat`` (sigma, relative to its light)."""
    x, y, bw, bh = bbox
    h, w = flat.shape
    m = s.edge_margin_px
    x0, y0, x1, y1 = max(x - m, 0), max(y - m, 0), min(x + bw + m, w), min(y + bh + m, h)
    crop = flat[y0:y1, x0:x1]
    # the two levels: the part's interior and the belt's ring, by the crossing of Otsu's
    # split within the box (robust to the share of each)
    sample = crop[::3, ::3]  # (the levels from every 9th pixel: as good, 9 times cheaper)
    belt_level, part_level = _two_levels(sample)
    level = 0.5 * (part_level + belt_level)
    loops = iso_loops(flat, level, (y0, y1, x0, x1))
    if not loops:
        return None, [], [], False
    loop = loops[0]
    holes = _holes(flat, (y0, y1, x0, x1), loop, loops[1:], level, s)
    # hard edges (a render's, no pixel partly covered): hardly a pixel between the two
    # levels along the edge, where a camera's (area-sampled, blurred) has one or more
    # for each pixel of its length
    c = part_level - belt_level
    # (the grey in 1/64 steps of the contrast for the top-hats: uint8, four times faster
    # than on floats, the step 16 of them; and the pixels below the level, in one pass)
    unit = c / 64.0
    below, grey8, between = _edge_pixels(
        flat[y0:y1],
        x0,
        x1,
        *np.float32([level, belt_level + 0.2 * c, part_level - 0.2 * c, belt_level, unit]),
    )
    length = path_length(loop)
    hard = between < 0.3 * length
    if not hard:
        loop = _local_passes(crop, loop, belt_level, part_level, False)
        holes = [(_local_passes(crop, q, b, p, True), b, p) for q, b, p in holes]
    # dips inside the loop (more than 6 px in: a part's side face or bevel seen beside
    # its edge is no gap) and rises outside it (4 to 8 px out): valleys
    # (ridges) narrower than 8 px, a quarter of the contrast deep (a black, white
    # top-hat: a step, a part's side face or bevel seen at its edge, or a slowly wrong
    # light makes neither)
    # (and well above the noise: the closing's value is itself a few sigma up)
    step = max(0.25 * c, _NOISE_STEPS * noise)
    gaps = [(k, gx + x0, gy + y0) for k, gx, gy in _narrow(loop, below, grey8, step / unit, s)]
    return loop + (x0, y0), [q + (x0, y0) for q, _, _ in holes], gaps, hard


def _narrow(
    loop: np.ndarray, below: np.ndarray, grey8: np.ndarray, over: float, s: ContourSettings
) -> list[tuple[str, float, float]]:
    """The gaps and tabs too narrow to reach halfway about the ``loop`` (in the box's
    pixels; ``below``: 1 where the box is below the level; ``grey8``: its grey in steps
    of ``over``'s unit): (kind, x, y) of each place of at least ``gap_min_px``."""
    # (a dip that reaches halfway is a hole the image shows, and its rim is no gap; a
    # rise that does is another part)
    gaps = []
    region = None
    for kind, where in _dips_and_rises(grey8, below, over):
        if where is None or not where.any():  # (most images: no band needed)
            continue
        # the bands, by the distance from the loop's inside (outside): 6 px in, 4 to 8 out
        if region is None:
            region = np.zeros(grey8.shape, np.uint8)
            loop16 = np.round(loop * 16).astype(np.int32).reshape(-1, 1, 2)
            cv2.fillPoly(region, [loop16], 1, shift=4)
        if kind == "gap":
            where &= cv2.distanceTransform(region, cv2.DIST_L2, cv2.DIST_MASK_3) > 6.0
        else:
            out_d = cv2.distanceTransform(1 - region, cv2.DIST_L2, cv2.DIST_MASK_3)
            where &= (out_d > 4.0) & (out_d <= 8.0)
        if not where.any():
            continue
        n, _, stats, cents = cv2.connectedComponentsWithStats(where.astype(np.uint8), 8)
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] >= s.gap_min_px:
                gaps.append((kind, float(cents[k, 0]), float(cents[k, 1])))
    return gaps


_NEAR = ellipse(7)  # (within 3 px: near)
_SQUARE = np.ones((9, 9), np.uint8)
_BESIDE = np.ones((3, 3), np.uint8)
# (its offsets, nearest first: where a pixel near an edge finds the other side at once)
_REACH = np.argwhere(_NEAR) - 3
_REACH = np.ascontiguousarray(_REACH[np.argsort(np.hypot(*_REACH.T), kind="stable")])


def _dips_and_rises(grey8: np.ndarray, below: np.ndarray, over: float):
    """("gap", the pixels away from the belt whose black top-hat is ``over`` or more) and
    ("tab", the pixels away from the part whose white top-hat is), None for no pixel:
    each top-hat over the 9 px ball, worked out only where it can be so high (away from
    the belt: no pixel of ``below``, 1 where the box is below the level, within the 7 px
    ellipse; from the part: no pixel above it). A closing is at most the 9 x 9 square's
    maximum, an opening at least its minimum (the ball lies inside the square): where no
    pixel's square stands ``over`` above (below) it, the top-hat cannot, and the answer,
    no pixel, is known without it or the dilations that say what is away (most boxes: a
    part's face has no dip, and a pixel's square stands so high only near its edge, where
    the other side is a pixel or two off)."""
    square, ball, beside = _SQUARE, ellipse(9), _BESIDE
    for kind, side, high, low, ring, op in (
        ("gap", 1, cv2.dilate(grey8, square), grey8, cv2.dilate(below, beside), cv2.MORPH_BLACKHAT),
        ("tab", 0, grey8, cv2.erode(grey8, square), cv2.erode(below, beside), cv2.MORPH_TOPHAT),
    ):
        if not _any_far_above(high, low, below, ring, side, over, _REACH):
            yield kind, None  # (no pixel)
            continue
        near = cv2.dilate(below if side else 1 - below, _NEAR)
        yield kind, (near == 0) & (cv2.morphologyEx(grey8, op, ball) > over)


def find_part_contours(
    image: np.ndarray, settings: ContourSettings | None = None
) -> list[np.ndarray]:
    """The outer contours of the parts in ``image``, largest part first.

    Args:
        image: A grey (H, W) or BGR (H, W, 3) array, as OpenCV reads it.
        settings: Tuning; the defaults suit a part filling a few percent of the view.

    Returns:
        One (N, 2) float array of (x, y) pixel coordinates per part, ordered so that
        its shoelace area in (x, y) is positive, refined to sub-pixel precision
        (:attr:`PartContour.outer` of :func:`find_parts`).

    Raises:
        VisionError: not an image. NoPartError: no part in view. PartCutError: a part
        touches the image border.
    """
    return [p.outer for p in find_parts(image, settings)]


def find_parts(image: np.ndarray, settings: ContourSettings | None = None) -> list[PartContour]:
    """The parts in ``image``, largest first: each one's outer contour and its holes', to
    sub-pixel precision (see :func:`find_part_contours` for the arguments and errors;
    a hole is belt seen through the part, at least ``min_hole_px`` in area)."""
    s = settings or ContourSettings()
    grey = _grey(image)
    light = belt_light(grey, s)
    flat, noise = flat_in(grey, light, s)  # the parts' neighbourhood only
    mask, flat, _ = _mask_of(flat)
    oy, ox = light.near[0].start, light.near[1].start
    h, w = grey.shape
    if s.morph_px > 1:  # specks, pinholes and ragged edges: for finding the parts only
        k = ellipse(s.morph_px)
        mask = cv2.morphologyEx(cv2.morphologyEx(mask, cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    parts = []
    for c in contours:
        area = cv2.contourArea(c)
        if area < s.min_area_px:
            continue
        hull = cv2.contourArea(cv2.convexHull(c))
        if hull <= 0 or area / hull < s.min_solidity:
            continue
        x, y, bw, bh = cv2.boundingRect(c)
        if x + ox <= 0 or y + oy <= 0 or x + ox + bw >= w or y + oy + bh >= h:
            raise PartCutError((x + ox, y + oy, bw, bh))
        parts.append((area, (x, y, bw, bh)))
    if not parts:
        raise NoPartError(
            "no part in view: nothing differs from the belt by more than noise "
            f"(smallest part area {s.min_area_px:.0f} px^2)"
        )
    parts.sort(key=lambda p: -p[0])
    out = []
    for _, bbox in parts:
        edge, holes, gaps, hard = _edge(flat, bbox, noise, s)
        if edge is None:
            continue
        for kind, gx, gy in gaps:
            warnings.warn(NarrowFeatureWarning(kind, gx + ox, gy + oy), stacklevel=2)
        out.append(
            PartContour(
                _oriented(edge, hard, s.smooth_px, 1.0, (ox, oy)),
                tuple(_oriented(e, hard, s.smooth_px, -1.0, (ox, oy)) for e in holes),
            )
        )
    if not out:
        raise NoPartError("no part in view: no edge found around the parts' places")
    return out


def _oriented(
    edge: np.ndarray, hard: bool, smooth_px: float, sign: float, at: tuple[float, float]
) -> np.ndarray:
    """An edge loop moved by ``at`` (x, y), smoothed where the image's edges are hard (a
    staircase of half-pixel steps), its shoelace area of ``sign``, starting at its
    topmost point (the leftmost of those), as OpenCV's contours begin."""
    if hard:
        edge, at = _smoothed(edge + at, smooth_px), (0.0, 0.0)
    return begun_at_top(np.ascontiguousarray(edge, dtype=np.float64), sign, *at)


def _smoothed(loop: np.ndarray, sigma_px: float) -> np.ndarray:
    """The closed loop resampled every half pixel along its length and smoothed there by
    a Gaussian of ``sigma_px``: an image with hard edges (no pixel partly covered, a
    render's) gives a staircase of half-pixel steps that would turn a tangent tool to
    and fro."""
    closed = np.vstack([loop, loop[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    n = max(int(s[-1] / 0.5), 8)
    t = np.arange(n) * (s[-1] / n)
    pts = np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])
    if sigma_px <= 0:
        return pts
    half = int(np.ceil(3.0 * sigma_px / (s[-1] / n)))
    k = np.exp(-0.5 * ((np.arange(-half, half + 1) * (s[-1] / n)) / sigma_px) ** 2)
    k /= k.sum()
    wrapped = np.vstack([pts[-half:], pts, pts[:half]]) if half else pts
    return np.column_stack([np.convolve(wrapped[:, i], k, mode="valid") for i in range(2)])
