"""Images of hard parts with their exact outline: a test set for the vision's edges.

Each part is a polygon in pixel coordinates (x right, y down, (0, 0) the centre of the
top-left pixel): narrow slots and tabs (2-6 px), sharp convex and concave corners,
rounded corners, thin teeth, and a part photographed at a third of the resolution and
scaled up 3x. An image is rendered by area sampling (each pixel the fraction of its
square the part covers, from an 8x supersampled fill), then made harder as a camera
would: a light gradient across the view (0.6 to 1.25), a blur (Gaussian), noise
(Gaussian, in grey levels), either polarity (a light part on a dark belt, or the
reverse). The true outline is known exactly, so an edge finder can be scored in pixels
both ways (:func:`edge_errors_px`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision.toolpath import polyline_distances

__all__ = [
    "EdgeImage",
    "Narrow",
    "closed_outline",
    "edge_errors_px",
    "hard_images",
    "holed_plate",
    "reported",
    "hard_parts",
    "render_part",
]

_SUPER = 8  # supersampling of the area rendering, per axis


@dataclass(frozen=True)
class EdgeImage:
    """A rendered part and its truth.

    Attributes:
        name: What the part and the degradations are.
        image: (H, W) uint8 grey image.
        outline_px: The true outline, (N, 2) (x, y) [px], a closed polygon.
        narrow: Each gap, slot or tab of the part narrower than 4 px, the places a
            blurred image may close or lose (:func:`closed_outline`).
    """

    name: str
    image: np.ndarray
    outline_px: np.ndarray
    narrow: tuple[Narrow, ...] = ()


@dataclass(frozen=True)
class Narrow:
    """A gap or slot of a test part narrower than 4 px.

    Attributes:
        x_px, y_px: Its middle [px].
        width_px: Its width [px].
        drop: The outline's vertex indices that closing it leaves out.
        kind: ``gap`` (a slot into the part) or ``tab`` (a strip out of it).
    """

    x_px: float
    y_px: float
    width_px: float
    drop: tuple[int, ...]
    kind: str = "gap"


def closed_outline(outline_px: np.ndarray, closed: list[Narrow]) -> np.ndarray:
    """The outline with the gaps ``closed`` closed: what an image too blurred to show
    them can at best give."""
    drop = {i for n in closed for i in n.drop}
    return np.asarray([p for i, p in enumerate(outline_px) if i not in drop])


def _rect_with_slots(x0: float, y0: float, w: float, h: float) -> tuple[np.ndarray, list]:
    """A plate with slots 2, 3, 4, 6 px wide cut down from its top edge (30 px deep) and
    tabs 2, 4, 6 px wide standing out of its bottom edge (16 px long)."""
    pts = [(x0, y0)]
    narrow = []
    x = x0 + 20.0
    for width in (2.0, 3.0, 4.0, 6.0):
        if width < 4.0:
            k = len(pts)
            narrow.append(Narrow(x + width / 2, y0 + 15.0, width, (k + 1, k + 2)))
        pts += [(x, y0), (x, y0 + 30.0), (x + width, y0 + 30.0), (x + width, y0)]
        x += width + 24.0
    pts.append((x0 + w, y0))
    pts.append((x0 + w, y0 + h))
    x = x0 + w - 24.0
    for width in (2.0, 4.0, 6.0):
        if width < 4.0:
            k = len(pts)
            narrow.append(Narrow(x - width / 2, y0 + h + 8.0, width, (k + 1, k + 2), "tab"))
        pts += [(x, y0 + h), (x, y0 + h + 16.0), (x - width, y0 + h + 16.0), (x - width, y0 + h)]
        x -= width + 30.0
    pts.append((x0, y0 + h))
    return np.array(pts, dtype=float), narrow


def _star(cx: float, cy: float, r_out: float, r_in: float, n: int, turn: float) -> np.ndarray:
    """A star: sharp convex points and sharp concave corners."""
    k = np.arange(2 * n)
    r = np.where(k % 2 == 0, r_out, r_in)
    a = turn + k * math.pi / n
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def _rounded_box(cx: float, cy: float, w: float, h: float, radius: float) -> np.ndarray:
    """A box with rounded corners (arcs of ``radius``, 4 points a degree)."""
    out = []
    for sx, sy, a0 in ((1, 1, 0.0), (-1, 1, 90.0), (-1, -1, 180.0), (1, -1, 270.0)):
        ccx, ccy = cx + sx * (w / 2 - radius), cy + sy * (h / 2 - radius)
        for a in np.radians(np.arange(a0, a0 + 90.0, 0.25)):
            out.append((ccx + radius * math.cos(a), ccy + radius * math.sin(a)))
    return np.array(out)


def _comb(
    x0: float, y0: float, n: int, tooth: float, gap: float, depth: float
) -> tuple[np.ndarray, list]:
    """A bar with ``n`` thin teeth standing up from it, ``gap`` apart."""
    pts = [(x0, y0 + depth + 30.0), (x0, y0 + depth), (x0 + gap, y0 + depth)]
    narrow = []
    x = x0 + gap
    for i in range(n):
        pts += [(x, y0), (x + tooth, y0)]
        x += tooth
        if i < n - 1:  # the gap to the next tooth: its two bottom corners
            k = len(pts)
            if gap < 4.0:
                narrow.append(Narrow(x + gap / 2, y0 + depth / 2, gap, (k, k + 1)))
            pts += [(x, y0 + depth), (x + gap, y0 + depth)]
            x += gap
    pts += [(x, y0 + depth), (x + gap, y0 + depth), (x + gap, y0 + depth + 30.0)]
    return np.array(pts, dtype=float), narrow


def render_part(
    outline_px: np.ndarray,
    shape: tuple[int, int],
    *,
    belt: float = 50.0,
    part: float = 170.0,
    gradient: tuple[float, float] | None = None,
    blur_px: float = 0.0,
    noise: float = 0.0,
    seed: int = 0,
    scale: int = 1,
    holes_px: tuple[np.ndarray, ...] = (),
) -> np.ndarray:
    """The part's image (H, W) uint8, area-sampled; ``gradient`` (lo, hi): the light
    across the view (x), ``blur_px`` the Gaussian sigma, ``noise`` its sigma in grey
    levels (seeded); ``scale`` > 1: taken at 1/scale of the resolution and scaled up
    (bilinear) before the light, blur and noise; ``holes_px``: polygons inside the
    outline where the belt shows through."""
    h, w = shape
    if scale > 1:  # (a low pixel k's centre is at high (k + 0.5) scale - 0.5)
        low = (outline_px + 0.5) / scale - 0.5
        small = render_part(
            low,
            (h // scale, w // scale),
            belt=belt,
            part=part,
            holes_px=tuple((q + 0.5) / scale - 0.5 for q in holes_px),
        )
        img = cv2.resize(small.astype(np.float64), (w, h), interpolation=cv2.INTER_LINEAR)
        return _degraded(img, gradient, blur_px, noise, seed)
    big = np.zeros((h * _SUPER, w * _SUPER), np.uint8)

    def fixed(poly: np.ndarray) -> np.ndarray:
        # pixel (x, y)'s square is [x - 0.5, x + 0.5]: supersample s covers [s/S - 0.5, ...]
        pts = np.round((np.asarray(poly) + 0.5) * _SUPER * 16 - 0.5 * 16).astype(np.int32)
        return pts.reshape(-1, 1, 2)

    cv2.fillPoly(big, [fixed(outline_px)], 255, lineType=cv2.LINE_8, shift=4)
    if holes_px:
        cv2.fillPoly(big, [fixed(q) for q in holes_px], 0, lineType=cv2.LINE_8, shift=4)
    cover = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA).astype(np.float64) / 255.0
    return _degraded(belt + (part - belt) * cover, gradient, blur_px, noise, seed)


def _degraded(img, gradient, blur_px, noise, seed) -> np.ndarray:
    h, w = img.shape
    if gradient is not None:
        lo, hi = gradient
        img = img * np.linspace(lo, hi, w)[None, :]
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    if noise > 0:
        img = img + np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def holed_plate() -> tuple[np.ndarray, tuple[np.ndarray, ...], tuple[int, int]]:
    """A rounded plate with two holes (a round one 36 px across, a slot 40 x 16 px with
    square corners, turned 0.4 rad) in a view three times its size: its outline, holes
    [px] and the image's shape."""
    plate = _rounded_box(260.0, 200.0, 240.0, 150.0, 14.0)
    t = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)
    round_hole = np.column_stack([205.3 + 18.0 * np.cos(t), 190.6 + 18.0 * np.sin(t)])
    c, s = math.cos(0.4), math.sin(0.4)
    slot = np.array([(-20.0, -8.0), (-20.0, 8.0), (20.0, 8.0), (20.0, -8.0)])
    slot = slot @ np.array([[c, s], [-s, c]]) + (312.7, 211.2)
    return plate, (round_hole, slot), (400, 520)


def hard_parts() -> list[tuple[str, np.ndarray, tuple[int, int], list]]:
    """(name, outline [px], image shape, narrow places) of the test set's parts: each
    in a view about three times its size (a part a camera frames)."""
    slots, slot_gaps = _rect_with_slots(130.0, 110.0, 260.0, 140.0)
    star = _star(260.0, 210.0, 110.0, 70.0, 7, 0.3)  # 14 corners, points of ~60 deg
    rounded = _rounded_box(260.0, 200.0, 250.0, 160.0, 12.0)
    comb, comb_gaps = _comb(100.0, 110.0, 12, 4.0, 4.0, 40.0)
    ell = np.array([(0, 0), (180, 0), (180, 60), (70, 60), (70, 150), (0, 150)], float)
    ell = ell @ np.array([[math.cos(0.3), math.sin(0.3)], [-math.sin(0.3), math.cos(0.3)]])
    ell = ell + (200.3, 110.7)
    return [
        ("slots and tabs", slots, (360, 520), slot_gaps),
        ("star", star, (420, 520), []),
        ("rounded box", rounded, (400, 520), []),
        ("teeth", comb, (300, 300), comb_gaps),
        ("L plate", ell, (400, 520), []),
        ("L plate at a third, scaled up 3x", ell, (400, 520), []),
    ]


CONDITIONS = {
    "clean": {},
    "gradient": {"gradient": (0.6, 1.25)},
    "blurred and noisy": {"gradient": (0.6, 1.25), "blur_px": 1.4, "noise": 11.0},
}
"""The test set's conditions: the issue's light gradient, blur (1.2-1.5 px) and noise
(10-12 grey levels)."""


def hard_images() -> list[tuple[str, str, EdgeImage]]:
    """Every part in every condition and both polarities: (condition, polarity,
    image)."""
    out = []
    for name, outline, shape, narrow in hard_parts():
        scale = 3 if "scaled up" in name else 1
        for cond, kw in CONDITIONS.items():
            for polarity, (belt, part) in (
                ("light part", (50.0, 170.0)),
                ("dark part", (170.0, 50.0)),
            ):
                img = render_part(outline, shape, belt=belt, part=part, scale=scale, seed=7, **kw)
                out.append((cond, polarity, EdgeImage(name, img, outline, tuple(narrow))))
    return out


def edge_errors_px(
    found: np.ndarray, true: np.ndarray, closed: list[Narrow] | tuple[Narrow, ...] = ()
) -> np.ndarray:
    """Distances both ways [px]: each found point to the true outline, and the true
    outline (sampled every 0.1 px) to the found one (both closed). With ``closed``
    (narrow places the finder said it could not resolve): the truth is the outline with
    them closed (:func:`closed_outline`), and a found point may lie on either outline
    (the contour may run part way into such a gap)."""
    found = np.asarray(found, dtype=float)
    true = np.asarray(true, dtype=float)
    shut = closed_outline(true, list(closed)) if closed else true
    ring = np.vstack([shut, shut[:1]])
    there = _distances(found, ring)
    if closed:
        there = np.minimum(there, _distances(found, np.vstack([true, true[:1]])))
    dense = []
    for p, q in zip(ring[:-1], ring[1:], strict=True):
        n = max(int(math.ceil(np.linalg.norm(q - p) / 0.1)), 1)
        t = np.arange(n)[:, None] / n
        dense.append(p + t * (q - p))
    back = _distances(np.vstack(dense), np.vstack([found, found[:1]]))
    return np.concatenate([there, back])


def reported(narrow: tuple[Narrow, ...], warned: list[tuple[str, float, float]]) -> list[Narrow]:
    """The narrow places a finder's warnings (kind, x, y [px]) name: the same kind,
    within 4 px across and 20 px along."""
    return [
        n
        for n in narrow
        if any(k == n.kind and abs(x - n.x_px) < 4 and abs(y - n.y_px) < 20 for k, x, y in warned)
    ]


def _distances(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """:func:`vision.toolpath.polyline_distances` in blocks of points (its work is points
    x segments in memory), each block against the runs of segments that come near it."""
    out = np.empty(len(points))
    a, b = line[:-1], line[1:]
    seg_lo, seg_hi = np.minimum(a, b), np.maximum(a, b)
    for k in range(0, len(points), 256):
        block = points[k : k + 256]
        # within reach: a segment whose box comes within the farthest nearest vertex
        reach = np.sqrt(((block[:, None, :] - line[None, :, :]) ** 2).sum(-1)).min(1).max()
        lo, hi = block.min(axis=0) - reach - 1.0, block.max(axis=0) + reach + 1.0
        near = np.flatnonzero(np.all((seg_hi >= lo) & (seg_lo <= hi), axis=1))
        runs = np.split(near, np.flatnonzero(np.diff(near) > 1) + 1)
        out[k : k + 256] = np.min(
            [polyline_distances(block, line[r[0] : r[-1] + 2]) for r in runs], axis=0
        )
    return out
