"""The vision's settings, what it returns and what it raises: :class:`ContourSettings`,
:class:`PartContour` (a part's outer contour and its holes), and the errors and the
warning of a picture it cannot read as asked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from control.errors import TwincellError

__all__ = [
    "ContourSettings",
    "NarrowFeatureWarning",
    "NoPartError",
    "PartContour",
    "PartCutError",
    "VisionError",
]


class VisionError(TwincellError):
    """An image cannot be turned into part contours."""


class NoPartError(VisionError):
    """No part is in view (nothing passes the area and shape tests)."""


class NarrowFeatureWarning(UserWarning):
    """A gap, slot, tab or tooth of a part narrower than the image resolves: the contour
    closes the gap (or leaves out the tab) there.

    Attributes:
        kind: ``gap`` (a dip inside the part) or ``tab`` (a rise outside it).
        x_px, y_px: Where (the middle of the dip or rise) [px].
    """

    def __init__(self, kind: str, x_px: float, y_px: float) -> None:
        what = "a gap or slot" if kind == "gap" else "a tab or tooth"
        done = "closes it" if kind == "gap" else "leaves it out"
        super().__init__(
            f"{what} near ({x_px:.0f}, {y_px:.0f}) px is narrower than the image resolves: "
            f"the contour {done} there (a sharper or closer camera sees it)"
        )
        self.kind, self.x_px, self.y_px = kind, x_px, y_px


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
            pinholes and ragged edges), 0 for none: for finding the part only.
        denoise_above: The belt's noise (relative to its light) above which the image
            is denoised before the edge is taken (a sharp clean image is not).
        edge_margin_px: The margin around a part's box in which its edge is sought [px].
        gap_min_px: Smallest dip (rise) reported as a gap (tab) too narrow to see [px^2].
        smooth_px: The edge's smoothing along its length (a Gaussian's sigma) [px].
        min_hole_px: Smallest hole area [px^2]; a smaller dark spot inside a part is
            dirt or noise (a hole too narrow to reach the halfway level is reported as a
            gap instead).
    """

    min_area_px: float = 400.0
    min_solidity: float = 0.5
    light_blur_frac: float = 0.25
    denoise_px: float = 1.0
    morph_px: int = 3
    denoise_above: float = 0.02
    edge_margin_px: int = 8
    smooth_px: float = 0.7
    gap_min_px: int = 3
    min_hole_px: float = 20.0


@dataclass(frozen=True)
class PartContour:
    """One part seen: its outer contour and its holes' contours.

    Attributes:
        outer: (N, 2) (x, y) [px], its shoelace area positive, starting at its topmost
            point.
        holes: Each (M, 2) (x, y) [px], its shoelace area negative (the other way round
            from the outer contour), largest first.
    """

    outer: np.ndarray
    holes: tuple[np.ndarray, ...] = ()
