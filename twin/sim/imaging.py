"""The twin camera's pixels along a part's edge as a sensor's: each the mean of the scene
over the pixel's area, from the part's own geometry.

PyBullet's renderer decides each pixel at one point: a part's edge is a step between
two pixels, placed to the nearest pixel (to the nearest sample, rendered n times the
size). An axis-aligned edge then sits at the same phase along its whole length, and the
vision's sub-pixel edge moves with where the part lies against the pixel grid (the L
plate's D_part 0.157 to 0.257 mm for shifts of a tenth of a millimetre, 3 x 3 samples).

Here the part's silhouette is projected exactly (its top and bottom faces and its side
walls, through the camera model that matches the renderer's pixel centres), each pixel
the boundary crosses is given the share of its square the silhouette covers (a polygon
clip, :func:`coverage`), and its colour is mixed from the part's and the belt's beside
it in that share. Pixels the boundary does not cross, and any near something else the
renderer drew (the arm before the part), keep the render's.

Coordinates are pixels, x to the right and y down, (0, 0) the centre of the top-left
pixel (OpenCV's convention); a pixel covers the square of side 1 about its centre.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from vision.camera import CameraModel

__all__ = ["area_edges", "coverage", "lens_blur", "sensor_noise", "silhouette_px"]

_NEAR = 5  # the neighbourhood the two colours at an edge pixel are taken from [px]


def silhouette_px(
    polygon: Polygon,
    thickness_m: float,
    position_m: np.ndarray,
    yaw_rad: float,
    camera: CameraModel,
) -> Polygon | MultiPolygon:
    """The outline the camera sees of a part (``polygon`` in its own frame [m], extruded
    to ``thickness_m``, placed at ``position_m`` turned ``yaw_rad`` about z), in pixels:
    the union of its two faces and its walls, holes where the view passes through."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    p = np.asarray(position_m, dtype=float)

    def project(ring: np.ndarray, z: float) -> np.ndarray:
        x, y = ring[:, 0], ring[:, 1]
        pts = np.column_stack([c * x - s * y + p[0], s * x + c * y + p[1], np.full(len(x), z)])
        return camera.project(pts + (0.0, 0.0, p[2]))

    rings = [np.asarray(polygon.exterior.coords)] + [
        np.asarray(r.coords) for r in polygon.interiors
    ]
    pieces = []
    for z in (0.0, thickness_m):
        outer, *holes = (project(r, z) for r in rings)
        pieces.append(Polygon(outer, holes))
    for ring in rings:
        low, high = project(ring, 0.0), project(ring, thickness_m)
        quads = np.stack([low[:-1], low[1:], high[1:], high[:-1]], axis=1)  # (n, 4, 2)
        walls = shapely.convex_hull(shapely.multipoints(quads))
        pieces.extend(w for w in walls if w.area > 0.0)
    return unary_union(pieces).buffer(0)


def coverage(
    shape: Polygon | MultiPolygon, size_px: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """The share of each pixel's square that ``shape`` (pixels) covers, (height, width)
    float32 in [0, 1]: exact (a clip of the square by the shape) in the band where its
    boundary passes within a pixel and a half (the second array, bool), 0 or 1 elsewhere."""
    w, h = size_px
    out = np.zeros((h, w), np.uint8)
    polygons = list(shape.geoms) if isinstance(shape, MultiPolygon) else [shape]
    scale = 256.0  # (cv2's sub-pixel drawing: 8 fractional bits)

    def fixed(ring) -> np.ndarray:
        return np.round(np.asarray(ring.coords) * scale).astype(np.int32).reshape(-1, 1, 2)

    for poly in polygons:
        cv2.fillPoly(out, [fixed(poly.exterior)], 1, cv2.LINE_8, shift=8)
        for hole in poly.interiors:
            cv2.fillPoly(out, [fixed(hole)], 0, cv2.LINE_8, shift=8)
    cov = out.astype(np.float32)
    band = np.zeros((h, w), np.uint8)
    for poly in polygons:
        rings = [poly.exterior, *poly.interiors]
        cv2.polylines(band, [fixed(r) for r in rings], True, 1, 3, cv2.LINE_8, shift=8)
    ys, xs = np.nonzero(band)
    if len(ys):
        boxes = shapely.box(xs - 0.5, ys - 0.5, xs + 0.5, ys + 0.5)
        shapely.prepare(shape)
        cov[ys, xs] = shapely.area(shapely.intersection(boxes, shape)).astype(np.float32)
    return cov, band > 0


def area_edges(
    image: np.ndarray,
    part_px: np.ndarray,
    other_px: np.ndarray,
    shape: Polygon | MultiPolygon,
) -> np.ndarray:
    """``image`` (H, W, 3 uint8, the render) with each pixel along ``shape``'s boundary
    the mean over its square: the part's colour and the belt's beside it mixed in the
    share :func:`coverage` gives. ``part_px``: where the render drew the part (H, W bool);
    ``other_px``: where it drew neither the part nor the belt (the arm: left alone, and
    the pixels next to it)."""
    h, w = image.shape[:2]
    cov, band = coverage(shape, (w, h))
    # the two colours from beside the pixel: the render's part where the whole square
    # is the part's, its belt where none is
    inside = (part_px & (cov >= 1.0)).astype(np.float32)
    outside = (~part_px & ~other_px & (cov <= 0.0)).astype(np.float32)
    k = (_NEAR, _NEAR)
    img = image.astype(np.float32)
    mixed = np.empty_like(img)
    n_in = cv2.boxFilter(inside, -1, k, normalize=False)
    n_out = cv2.boxFilter(outside, -1, k, normalize=False)
    for ch in range(img.shape[2]):
        a = cv2.boxFilter(img[:, :, ch] * inside, -1, k, normalize=False)
        b = cv2.boxFilter(img[:, :, ch] * outside, -1, k, normalize=False)
        a = a / np.maximum(n_in, 1.0)
        b = b / np.maximum(n_out, 1.0)
        mixed[:, :, ch] = cov * a + (1.0 - cov) * b
    near_other = cv2.dilate(other_px.astype(np.uint8), np.ones(k, np.uint8)) > 0
    # (the band's pixels all: the render may have put the step a pixel off the true edge)
    use = band & (n_in > 0) & (n_out > 0) & ~near_other
    out = image.copy()
    out[use] = np.clip(np.rint(mixed[use]), 0, 255).astype(np.uint8)
    return out


def lens_blur(image: np.ndarray, sigma_px: float) -> np.ndarray:
    """``image`` (uint8) through a lens's point spread, a Gaussian of ``sigma_px`` (0:
    as it is), rounded to the sensor's 8 bits. An edge's pixels mixed in their area's
    share still hold a bias of up to 0.05 px against the vision's linear interpolation
    between pixels (the L plate's centroid over an eighth-pixel sweep, 640 x 480); a
    blur of 0.8 px takes it to 0.024 px."""
    if sigma_px <= 0.0:
        return image
    blurred = cv2.GaussianBlur(image.astype(np.float32), (0, 0), sigma_px)
    return np.clip(np.rint(blurred), 0, 255).astype(np.uint8)


def sensor_noise(image: np.ndarray, sigma_grey: float, seed: int, picture: int) -> np.ndarray:
    """``image`` (uint8) with a sensor's noise: a Gaussian of ``sigma_grey`` grey levels
    on each pixel and channel, rounded and clipped to 8 bits (0: as it is); drawn from
    ``seed`` and the picture's number, so that the same run gives the same pictures."""
    if sigma_grey <= 0.0:
        return image
    rng = np.random.default_rng((seed, picture))
    noisy = image.astype(np.float32) + rng.normal(0.0, sigma_grey, image.shape).astype(np.float32)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
