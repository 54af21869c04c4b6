"""The twin camera's picture as a lens and a light make it, beyond the renderer's ideal
pinhole: the lens's distortion (the calibration's, so that the twin images as the real
camera does), the light's gradient across the view and the lens's fall-off to the
corners, a gain, the belt's own texture, fixed to the belt and riding with it, and the
part's specular highlight under a ring light.

PyBullet renders an ideal pinhole of the scene's field of view. A calibrated camera has
its own intrinsics and distortion (k1, k2, p1, p2, k3): each of its pixels sees the ray
OpenCV's model gives it, and :func:`distortion_maps` says where that ray falls in the
ideal render, so a remap of the render is the calibrated camera's picture. The vision,
which undistorts with the same model, then sees the part where it is.

Coordinates are pixels, x to the right and y down, (0, 0) the centre of the top-left
pixel (OpenCV's convention).
"""

from __future__ import annotations

import cv2
import numpy as np

from twin.sim.imaging import lens_blur, sensor_noise
from vision.camera import CameraModel

__all__ = [
    "TEXTURE_CELLS",
    "CameraOptics",
    "belt_texture",
    "distorted",
    "distortion_maps",
    "lighting",
]

_SPREAD = 0.742

TEXTURE_CELLS = 256
"""The belt texture's table of random values, this many grains each way (it repeats
after 256 grains: half a metre at 2 mm)."""


def distortion_maps(ideal: CameraModel, lens: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """For each pixel of ``lens``'s picture (its intrinsics and distortion, its size),
    where in the ``ideal`` render (the same pose, no distortion) its ray falls: the x and
    y maps (H, W float32) for ``cv2.remap``."""
    w, h = lens.size_px
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    pts = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
    # each pixel's ray, undistorted (OpenCV's iterative inverse of the lens model)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
    norm = cv2.undistortPoints(pts, lens.K, lens.dist, None, None, criteria=crit).reshape(-1, 2)
    K = ideal.K
    mx = K[0, 0] * norm[:, 0] + K[0, 1] * norm[:, 1] + K[0, 2]
    my = K[1, 1] * norm[:, 1] + K[1, 2]
    return mx.reshape(h, w).astype(np.float32), my.reshape(h, w).astype(np.float32)


def distorted(image: np.ndarray, maps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The ideal render ``image`` as the calibrated lens sees it (:func:`distortion_maps`),
    bilinear, the edge of the render held where a ray falls outside it."""
    return cv2.remap(image, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def lighting(
    image: np.ndarray, gradient: tuple[float, float], vignetting: float, gain: float
) -> np.ndarray:
    """``image`` (uint8) under an uneven light and through a lens that dims its corners:
    each pixel times ``gain`` (1 + gx (x / W - 1/2) + gy (y / H - 1/2)) (1 - vignetting
    r^2), r the distance from the centre over the corner's; rounded and clipped to 8
    bits (a gain too high saturates, as a sensor does). As it is for no gradient, no
    vignetting and a gain of 1."""
    gx, gy = gradient
    if gx == 0.0 and gy == 0.0 and vignetting == 0.0 and gain == 1.0:
        return image
    h, w = image.shape[:2]
    u = (np.arange(w, dtype=np.float32) + 0.5) / w - 0.5
    v = (np.arange(h, dtype=np.float32) + 0.5) / h - 0.5
    r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 0.5
    factor = gain * (1.0 + gx * u[None, :] + gy * v[:, None]) * (1.0 - vignetting * r2)
    out = image.astype(np.float32) * (factor[:, :, None] if image.ndim == 3 else factor)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def belt_texture(
    belt_xy_m: np.ndarray, grain_m: float, amplitude_grey: float, seed: int
) -> np.ndarray:
    """The belt's texture at the belt points ``belt_xy_m`` (H, W, 2) [m, the belt's own
    frame: where each pixel's point of the belt was at q7 = 0]: value noise, a seeded
    table of normal values every ``grain_m`` interpolated smoothly (a fabric's or a
    rubber's grain), scaled to ``amplitude_grey`` grey levels (its sigma); (H, W)
    float32 to add to the belt's pixels."""
    table = np.random.default_rng(seed).normal(0.0, 1.0, (TEXTURE_CELLS, TEXTURE_CELLS))
    g = belt_xy_m / grain_m
    i0 = np.floor(g).astype(np.int64)
    f = g - i0
    f = f * f * (3.0 - 2.0 * f)  # (smoothstep: no creases along the grains' lines)
    ix, iy = i0[..., 0] % TEXTURE_CELLS, i0[..., 1] % TEXTURE_CELLS
    jx, jy = (ix + 1) % TEXTURE_CELLS, (iy + 1) % TEXTURE_CELLS
    fx, fy = f[..., 0], f[..., 1]
    top = table[iy, ix] * (1.0 - fx) + table[iy, jx] * fx
    bottom = table[jy, ix] * (1.0 - fx) + table[jy, jx] * fx
    value = top * (1.0 - fy) + bottom * fy
    # (the interpolation narrows the values' spread to 0.742 of theirs, the root of the
    # mean over a grain of the weights' squares: scaled back to a sigma of 1)
    return (value * (amplitude_grey / _SPREAD)).astype(np.float32)


class CameraOptics:
    """What the twin's camera does to PyBullet's render, for one camera and view: the
    belt's texture and the part's highlight before the edge pixels are mixed (they take
    the colours beside them), and after them the lens's distortion, the light, the lens's
    blur and the sensor's noise (:mod:`twin.sim.imaging`). Its maps are made on first use and kept
    (the camera does not move).

    Args:
        settings: The scene's ``[camera]`` (:class:`twin.files.camera.CameraSettings`).
        ideal: The render's own pinhole (the scene's field of view, its view).
        belt_z_m: The belt's top, where its texture lies [m].
        direction: The belt's direction of travel (unit, cell frame).
    """

    def __init__(self, settings, ideal: CameraModel, belt_z_m: float, direction) -> None:
        self.settings = settings
        self.ideal = ideal
        self.belt_z_m = belt_z_m
        self.direction = np.asarray(direction, dtype=float)[:2]
        self._maps: tuple[np.ndarray, np.ndarray] | None | bool = False  # (False: not yet)
        self._belt_xy: np.ndarray | None = None

    def lens_maps(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The distortion's maps, or None where the camera is the ideal pinhole (no
        calibration, or one that says so)."""
        if self._maps is False:
            lens = self.settings.model()
            same = np.allclose(lens.K, self.ideal.K) and not np.any(lens.dist)
            self._maps = None if same else distortion_maps(self.ideal, lens)
        return self._maps  # type: ignore[return-value]

    def textured(self, image: np.ndarray, belt_px: np.ndarray, q7_m: float) -> np.ndarray:
        """``image`` with the belt's texture on the pixels ``belt_px`` (H, W bool: the
        render drew the belt over the whole pixel), the belt moved on by ``q7_m``."""
        s = self.settings
        if s.belt_texture_grey <= 0.0 or not belt_px.any():
            return image
        if self._belt_xy is None:  # each pixel's point on the belt's plane (the camera's)
            h, w = image.shape[:2]
            ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
            pts = np.column_stack([xs.ravel(), ys.ravel()])
            self._belt_xy = self.ideal.pixels_to_plane(pts, self.belt_z_m)[:, :2].reshape(h, w, 2)
        here = self._belt_xy - q7_m * self.direction  # (where it was at q7 = 0)
        grain = belt_texture(here, s.belt_texture_mm / 1000.0, s.belt_texture_grey, s.noise_seed)
        out = image.astype(np.float32)
        out[belt_px] += grain[belt_px][:, None]
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def highlighted(self, image: np.ndarray, part_px: np.ndarray, top_z_m: float) -> np.ndarray:
        """``image`` with the part's specular highlight on the pixels ``part_px`` (H, W
        bool: the render drew the part over the whole pixel): a ring light about the lens
        mirrors in a flat top where the camera looks straight down on it, its foot on the
        top's plane; there each pixel is brighter by ``part_highlight``, less with the
        distance d from it on the plane, exp(-d^2 / 2 r^2), r = ``part_highlight_mm``."""
        s = self.settings
        if s.part_highlight <= 0.0 or not part_px.any():
            return image
        cam = self.ideal
        foot = cam.p_cell_cam_m[:2]  # (the camera's foot: straight below it)
        ys, xs = np.nonzero(part_px)
        on_top = cam.pixels_to_plane(np.column_stack([xs, ys]).astype(float), top_z_m)
        d2 = np.sum((on_top[:, :2] - foot) ** 2, axis=1)
        r = s.part_highlight_mm / 1000.0
        boost = 1.0 + s.part_highlight * np.exp(-0.5 * d2 / (r * r))
        out = image.astype(np.float32)
        out[ys, xs] *= boost[:, None].astype(np.float32)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def after_edges(self, image: np.ndarray, picture: int) -> np.ndarray:
        """The lens's distortion, the light, the lens's blur and the sensor's noise on
        ``image`` (the ``picture``-th the camera takes: its own noise)."""
        s = self.settings
        maps = self.lens_maps()
        if maps is not None:
            image = distorted(image, maps)
        image = lighting(image, s.light_gradient, s.vignetting, s.gain)
        image = lens_blur(image, s.blur_px)
        return sensor_noise(image, s.noise_grey, s.noise_seed, picture)
