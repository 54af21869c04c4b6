"""Where a part's edge is, in pixels, on a test set with exact ground truth
(vision.edge_images: slots and tabs of 2-6 px, sharp and rounded corners, teeth, a part
at a third of the resolution scaled up 3x; clean, under a light gradient, and blurred
and noisy; both polarities), and the iso-lines the edges are taken from."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from vision.contours import NarrowFeatureWarning, find_part_contours, find_parts
from vision.edge_images import (
    CONDITIONS,
    edge_errors_px,
    hard_images,
    holed_plate,
    render_part,
    reported,
)
from vision.isoline import iso_loops, signed_area

# (mean, p99, max) [px] each part is held to, per condition. The targets:
# clean and gradient 0.15 / 0.5 / 1.0, blurred and noisy 0.35 / 1.0 / 3.0. Where a part
# misses one, its own line says what it reaches (measured, with a little room): a
# narrow slot's or tooth's square corners 2-4 px apart are rounded by the area sampling
# itself; a blur of 1.4 px (and the denoising) rounds every sharp corner by up to 2 px;
# the low-resolution part's edges are a third as well placed.
_CLEAN = (0.15, 0.5, 1.0)
_BLURRED = (0.35, 1.0, 3.0)
_HELD = {
    ("slots and tabs", "clean"): (0.15, 0.6, 1.0),
    ("slots and tabs", "gradient"): (0.15, 0.6, 1.0),
    ("teeth", "clean"): (0.15, 0.7, 1.0),
    ("teeth", "gradient"): (0.2, 0.7, 1.0),
    ("slots and tabs", "blurred and noisy"): (0.35, 1.6, 3.0),
    ("star", "blurred and noisy"): (0.35, 1.7, 3.0),
    ("teeth", "blurred and noisy"): (0.5, 2.0, 3.0),
    ("L plate", "blurred and noisy"): (0.35, 1.1, 3.0),
}
_LOW_RES = {
    "clean": (0.5, 1.4, 2.0),
    "gradient": (0.6, 1.5, 2.2),
    "blurred and noisy": (0.65, 1.7, 3.2),
}

SET = hard_images()


def _found(image):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NarrowFeatureWarning)
        contour = find_part_contours(image)[0]
    warned = [(w.message.kind, w.message.x_px, w.message.y_px) for w in caught]
    return contour, warned


@pytest.mark.parametrize("cond, polarity, item", SET, ids=[f"{i.name}-{c}-{p}" for c, p, i in SET])
def test_edges_on_the_hard_set(cond, polarity, item):
    contour, warned = _found(item.image)
    closed = reported(item.narrow, warned)
    for w in warned:  # every warning names a narrow place of the part
        assert reported(item.narrow, [w]), (w, warned)
    err = edge_errors_px(contour, item.outline_px, closed)
    if "scaled up" in item.name:
        bound = _LOW_RES[cond]
    else:
        bound = _HELD.get((item.name, cond), _BLURRED if cond == "blurred and noisy" else _CLEAN)
    got = (float(err.mean()), float(np.percentile(err, 99)), float(err.max()))
    assert all(g <= b for g, b in zip(got, bound, strict=True)), (got, bound)


# a hole's bounds: the issue's, but for the slot hole's square corners 16 px apart under
# the blur (rounded by up to 1.5 px, as the slots' and tabs' are)
_HOLE_BLURRED = (0.35, 1.4, 3.0)


@pytest.mark.parametrize("cond", list(CONDITIONS))
@pytest.mark.parametrize("belt, part", [(50.0, 170.0), (170.0, 50.0)], ids=["light", "dark"])
def test_holes_are_found_and_placed_as_the_outline_is(cond, belt, part):
    plate, holes, shape = holed_plate()
    kw = CONDITIONS[cond]
    img = render_part(plate, shape, belt=belt, part=part, seed=7, holes_px=holes, **kw)
    (found,) = find_parts(img)
    assert np.allclose(found.outer, find_part_contours(img)[0])
    assert signed_area(found.outer) > 0
    assert len(found.holes) == 2, [len(h) for h in found.holes]
    assert all(signed_area(h) < 0 for h in found.holes)
    bound = _HOLE_BLURRED if cond == "blurred and noisy" else _CLEAN
    for true in holes:  # (matched by where they are: the largest first need not be)
        centre = true.mean(axis=0)
        seen = min(found.holes, key=lambda h: float(np.hypot(*(h.mean(axis=0) - centre))))
        err = edge_errors_px(seen, true)
        got = (float(err.mean()), float(np.percentile(err, 99)), float(err.max()))
        assert all(g <= b for g, b in zip(got, bound, strict=True)), (got, bound)


def test_specks_are_not_holes():
    """A dark speck inside the part smaller than ``min_hole_px`` (dirt) and a light speck
    on the belt are no holes."""
    plate, _, shape = holed_plate()
    speck = np.array([(250.0, 200.0), (253.0, 200.0), (253.0, 203.0), (250.0, 203.0)])
    img = render_part(plate, shape, holes_px=(speck,))
    img[40:44, 40:44] = 170
    (found,) = find_parts(img)
    assert found.holes == ()


def test_a_slot_or_tab_too_narrow_for_the_blur_is_reported_not_hidden():
    """Blurred 1.4 px (and denoised), the 2 px slot's dip never reaches halfway and the
    2 px tab's rise neither: each is named where it is; on the clean image, where they
    show, nothing is reported."""
    by = {(c, p): i for c, p, i in SET if i.name == "slots and tabs"}
    for polarity in ("light part", "dark part"):
        _, warned = _found(by[("blurred and noisy", polarity)].image)
        kinds = {n.kind for n in reported(by[("blurred and noisy", polarity)].narrow, warned)}
        assert {"gap", "tab"} <= kinds, warned
        assert any(k == "gap" and abs(x - 151.0) < 4 for k, x, _ in warned), warned
        _, clean = _found(by[("clean", polarity)].image)
        assert clean == []


def test_iso_lines_of_a_known_surface():
    """A paraboloid's iso-line at a level is a circle of known radius (the bilinear
    image's iso-line: within 0.01 px for a radius of 20 px), closed and ordered; a loop
    that runs off the image is left out."""
    y, x = np.mgrid[0:64, 0:80].astype(float)
    F = 1000.0 - ((x - 40.3) ** 2 + (y - 31.7) ** 2)
    (loop,) = iso_loops(F, 1000.0 - 20.0**2)
    r = np.hypot(loop[:, 0] - 40.3, loop[:, 1] - 31.7)
    assert np.max(np.abs(r - 20.0)) < 0.01
    steps = np.linalg.norm(np.diff(np.vstack([loop, loop[:1]]), axis=0), axis=1)
    assert steps.max() < 1.5  # neighbours along the loop, not a jumble
    assert abs(abs(signed_area(loop)) - math.pi * 400.0) < 2.0
    assert iso_loops(F, 1000.0 - 35.0**2) == []  # a circle larger than the view


def test_iso_lines_of_noise_that_cuts_more_edges_than_the_first_room():
    """Noise cut at its median: more cut edges than the kernel's first room (a loop round
    the view twice), so it counts them and walks again; the loops are those of a walk
    with room for every cell, and each closes on its neighbours."""
    from vision.isoline import _SEGMENTS, _loops

    F = np.random.default_rng(9).random((40, 50)).astype(np.float32)
    first = _loops(F, 0, F.shape[1], 0.5, _SEGMENTS, 8 * sum(F.shape))
    assert list(first[1]) == [-1]  # (the first room was too small)
    loops = iso_loops(F, 0.5)
    pts, starts, _ = _loops(F, 0, F.shape[1], 0.5, _SEGMENTS, 4 * F.size + 4)
    assert len(loops) == len(starts) - 1 > 50
    assert sorted(map(len, loops)) == sorted(np.diff(starts))
    for loop in loops:
        steps = np.linalg.norm(np.diff(np.vstack([loop, loop[:1]]), axis=0), axis=1)
        assert steps.max() <= math.sqrt(2.0) + 1e-9  # (two edges of one cell apart)


def test_iso_lines_of_a_window_are_those_of_its_copy():
    """A window of an image (its rows and columns, not a strided view) has the iso-lines
    of a copy of that window, to the bit, in the window's pixels; and a loop cut by the
    window's border is left out as by the copy's."""
    import cv2

    F = np.random.default_rng(4).random((60, 70)).astype(np.float32)
    F = cv2.GaussianBlur(F, (0, 0), 2.0)
    level = float(np.percentile(F, 10))  # (light blobs: loops inside every window)
    for box in ((0, 60, 0, 70), (5, 41, 9, 52), (17, 60, 0, 33)):
        y0, y1, x0, x1 = box
        want = iso_loops(F[y0:y1, x0:x1].copy(), level)
        got = iso_loops(F, level, box)
        assert len(got) == len(want) > 0
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    with pytest.raises(ValueError):
        iso_loops(F, 0.5, (3, 4, 0, 70))  # (one row: no cell)
