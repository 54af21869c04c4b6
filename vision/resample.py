"""OpenCV's sampling, compiled, to the bit: the arithmetic of its bilinear interpolation
(``cv2.resize``'s and ``cv2.remap``'s INTER_LINEAR in OpenCV 5: a fused multiply-add per
tap, emulated in float64, where the product of two float32 is exact), its 4 x 4 area
mean, and the passes of the light correction built on them. Each is checked against
OpenCV itself (tests/test_vision_resample.py), so a kernel here can replace the library
call without moving an edge.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba import uint8 as u8

__all__ = []


@njit(
    types.void(
        types.Array(u8, 2, "C", readonly=True), types.int64, types.Array(types.uint16, 1, "C")
    ),
    cache=True,
)
def _four_rows(img, i, rows):  # pragma: no cover - compiled
    """``rows``: the sums down the four image rows of block row ``i`` of the uint8 ``img``,
    column by column (whole rows: a loop the compiler vectorises)."""
    r0, r1, r2, r3 = img[4 * i], img[4 * i + 1], img[4 * i + 2], img[4 * i + 3]
    for k in range(rows.size):
        rows[k] = np.uint16(r0[k]) + np.uint16(r1[k]) + np.uint16(r2[k]) + np.uint16(r3[k])


@njit(types.Array(u8, 2, "C")(types.Array(u8, 2, "C", readonly=True)), cache=True)
def _quarter_mean(img):  # pragma: no cover - compiled
    """Each 4 x 4 block's mean of the uint8 ``img`` (C-ordered, its sides multiples of 4), rounded
    half to even: ``cv2.resize``'s INTER_AREA to a quarter, pixel for pixel. The four
    rows are summed first, whole (a loop the compiler vectorises), then each four
    columns: 0.03 ms against cv2's 0.37 ms for 1280 x 960."""
    h, w = img.shape[0] // 4, img.shape[1] // 4
    out = np.empty((h, w), np.uint8)
    rows = np.empty(4 * w, np.uint16)
    for i in range(h):
        _four_rows(img, i, rows)
        o = out[i]
        for j in range(w):
            s = rows[4 * j] + rows[4 * j + 1] + rows[4 * j + 2] + rows[4 * j + 3]
            q = s >> 4
            rest = s & 15
            o[j] = q + ((rest > 8) | ((rest == 8) & (q & 1)))
    return out


@njit(types.Array(types.float32, 2, "C")(types.Array(u8, 2, "C", readonly=True)), cache=True)
def _block_means(img):  # pragma: no cover - compiled
    """Each 4 x 4 block's mean of the uint8 ``img`` (C-ordered, its sides multiples of
    4) in float32: ``cv2.resize``'s INTER_AREA of ``img`` as float32, halved twice, to
    the bit (each sum of whole numbers and quarters is exact in float32, as is each
    quarter of it)."""
    h, w = img.shape[0] // 4, img.shape[1] // 4
    out = np.empty((h, w), np.float32)
    rows = np.empty(4 * w, np.uint16)
    for i in range(h):
        _four_rows(img, i, rows)
        o = out[i]
        for j in range(w):
            t = rows[4 * j] + rows[4 * j + 1] + rows[4 * j + 2] + rows[4 * j + 3]
            o[j] = np.float32(t) * np.float32(0.0625)
    return out


_F4 = types.Array(types.float32, 2, "A", readonly=True)


_F32 = types.float32


@njit(_F32(_F32, _F32, _F32), cache=True)
def _fma32(a, b, c):  # pragma: no cover - compiled
    """a * b + c rounded once to float32 (the product of two float32 is exact in float64):
    the fused multiply-add of OpenCV's bilinear interpolation."""
    return np.float32(np.float64(a) * np.float64(b) + np.float64(c))


@njit(_F32(_F32, _F32, _F32, types.boolean), cache=True)
def _lerp(a, b, t, fused):  # pragma: no cover - compiled
    """From ``a`` to ``b`` by ``t`` in float32: as cv2.resize does it (``fused``), or as
    numpy's a * (1 - t) + b * t."""
    if fused:
        return _fma32(b - a, t, a)
    return a * (np.float32(1.0) - t) + b * t


@njit(
    types.Tuple((types.int64, types.int64, _F32))(types.int64, types.int64, types.int64), cache=True
)
def _tap(at, n_src, n_dst):  # pragma: no cover - compiled
    """The bilinear taps at destination sample ``at`` of an enlargement from ``n_src`` to
    ``n_dst`` samples (centres aligned, edges held): the first source sample, the second,
    the weight of the second (float32)."""
    f = (at + 0.5) * (n_src / n_dst) - 0.5
    i = int(np.floor(f))
    t = np.float32(f - i)
    if i < 0:
        i, t = 0, np.float32(0.0)
    if i >= n_src - 1:
        i, t = n_src - 1, np.float32(0.0)
    return i, min(i + 1, n_src - 1), t


_I8V = types.Array(types.int64, 1, "C")


@njit(
    types.Tuple((_I8V, _I8V, types.Array(_F32, 1, "C")))(
        types.int64, types.int64, types.int64, types.int64
    ),
    cache=True,
)
def _taps(first, n, n_src, n_dst):  # pragma: no cover - compiled
    """:func:`_tap` of the ``n`` destination samples from ``first`` on: their first and
    second source samples and the second's weights, as arrays."""
    i0 = np.empty(n, np.int64)
    i1 = np.empty(n, np.int64)
    t = np.empty(n, np.float32)
    for j in range(n):
        i0[j], i1[j], t[j] = _tap(first + j, n_src, n_dst)
    return i0, i1, t


@njit(
    types.Tuple((types.Array(types.float32, 2, "C"), types.int64))(
        _F4,
        types.int64,
        types.int64,
        types.int64,
        types.int64,
        types.int64,
        types.int64,
        types.boolean,
    ),
    cache=True,
)
def _across(small, y0, x0, h, w, h_dst, w_dst, fused):  # pragma: no cover - compiled
    """The source rows of ``small`` that the place of ``h`` by ``w`` pixels from row ``y0``,
    column ``x0`` of its enlargement to ``h_dst`` by ``w_dst`` needs, each interpolated
    along the row once (:func:`_lerp`), and the first one's index: the rows the place's
    rows then mix two at a time."""
    hs, ws = small.shape
    ix0, ix1, tx = _taps(x0, w, ws, w_dst)
    first, _, _ = _tap(y0, hs, h_dst)
    _, last, _ = _tap(y0 + h - 1, hs, h_dst)
    across = np.empty((last - first + 1, w), np.float32)
    for i in range(first, last + 1):
        src = small[i]
        row = across[i - first]
        for j in range(w):
            row[j] = _lerp(src[ix0[j]], src[ix1[j]], tx[j], fused)
    return across, first


@njit(
    types.void(
        types.Array(u8, 2, "C", readonly=True),
        _F4,
        types.int64,
        types.int64,
        types.Array(types.float32, 2, "C"),
        types.boolean,
    ),
    cache=True,
    error_model="numpy",  # (a division by zero is inf, as numpy's: no check to stall the loop)
)
def _over_light(grey, small, y0, x0, out, fused):  # pragma: no cover - compiled
    """``out``: the image ``grey``'s pixels from row ``y0``, column ``x0`` over ``small``
    enlarged to the image bilinearly, a row's two taps then the column's
    (:func:`_lerp`), in one pass and without the enlarged light."""
    h_img, w_img = grey.shape
    h, w = out.shape
    hs = small.shape[0]
    across, first = _across(small, y0, x0, h, w, h_img, w_img, fused)
    light = np.empty(w, np.float32)
    for r in range(h):
        i0, i1, ty = _tap(y0 + r, hs, h_img)
        a, b = across[i0 - first], across[i1 - first]
        if fused:
            for j in range(w):
                light[j] = _fma32(b[j] - a[j], ty, a[j])
        else:
            for j in range(w):
                light[j] = a[j] * (np.float32(1.0) - ty) + b[j] * ty
        g = grey[y0 + r, x0 : x0 + w]
        o = out[r]
        for j in range(w):
            o[j] = np.float32(g[j]) / light[j]


@njit(_F32(types.Array(_F32, 2, "A", readonly=True), _F32, _F32), cache=True)
def _bilinear(img, x, y):  # pragma: no cover - compiled
    """``cv2.remap``'s INTER_LINEAR sample of the float32 ``img`` at (x, y), the border
    replicated: its arithmetic, to the bit."""
    h, w = img.shape
    fx0, fy0 = np.floor(x), np.floor(y)
    ix, iy = int(fx0), int(fy0)
    fx, fy = x - np.float32(fx0), y - np.float32(fy0)
    x0, x1 = min(max(ix, 0), w - 1), min(max(ix + 1, 0), w - 1)
    y0, y1 = min(max(iy, 0), h - 1), min(max(iy + 1, 0), h - 1)
    a0 = _fma32(img[y0, x1] - img[y0, x0], fx, img[y0, x0])
    a1 = _fma32(img[y1, x1] - img[y1, x0], fx, img[y1, x0])
    return _fma32(a1 - a0, fy, a0)


@njit(
    types.void(
        types.Array(u8, 2, "C", readonly=True),
        _F4,
        types.int64,
        types.int64,
        types.int64,
        types.int64,
        types.Array(u8, 2, "C"),
        types.float32,
    ),
    cache=True,
    error_model="numpy",
)
def _far_from_light(img, small, y0, x0, h_dst, w_dst, out, off):  # pragma: no cover - compiled
    """``out``: 255 where the uint8 ``img`` (from row ``y0``, column ``x0``) is more than
    ``off`` (relative) off ``small`` enlarged bilinearly to ``h_dst`` by ``w_dst`` (the
    numpy taps' arithmetic, :func:`_lerp` unfused), else 0: numpy's
    ``abs(img / light - 1) > off`` in float32, step for step, the light enlarged on the
    way (each source row interpolated along the row once, as the rows it serves would
    each have done it: the same numbers, and the loop over a row vectorised)."""
    h, w = out.shape
    hs = small.shape[0]
    across, first = _across(small, y0, x0, h, w, h_dst, w_dst, False)
    one = np.float32(1.0)
    for r in range(h):
        i0, i1, ty = _tap(y0 + r, hs, h_dst)
        a, b = across[i0 - first], across[i1 - first]
        g = img[y0 + r, x0 : x0 + w]
        o = out[r]
        for j in range(w):  # (without a branch: the compiler vectorises it)
            light = a[j] * (one - ty) + b[j] * ty  # (_lerp unfused)
            ratio = np.float32(np.float32(g[j]) / light) - one
            o[j] = np.uint8(255) * np.uint8(abs(ratio) > off)


_U1 = types.Array(u8, 2, "C")
_U1R = types.Array(u8, 2, "C", readonly=True)


@njit(
    types.boolean(
        _U1R, _F4, types.int64, types.int64, types.int64, types.int64, _U1, _U1, _U1R, _U1,
        types.float32,
    ),
    cache=True,
    error_model="numpy",
)  # fmt: skip
def _left_out_more(img, small, y0, x0, hd, wd, far, off, rough, out, off_by):  # pragma: no cover
    """One re-estimate's look at what stands off the light, its steps in one call
    (:func:`vision.light.belt_light`'s loop): ``far`` (:func:`_far_from_light` of ``img``
    from block row ``y0``, column ``x0``), grown a block each way (``cv2.dilate`` by a
    3 x 3 square, its border no pixel) into ``off`` (the place's blocks off the light);
    ``out`` (what the light is estimated without: ``rough`` or'ed with ``off`` there)
    made ``rough | off`` again. Whether ``out`` changed, so the light must be estimated
    again (where ``off`` stays, ``out`` does too)."""
    _far_from_light(img, small, y0, x0, hd, wd, far, off_by)
    h, w = far.shape
    across = np.empty((h, w), np.uint8)  # (the 3 x 3 square's max: along each row first)
    for i in range(h):
        f, o = far[i], across[i]
        if w == 1:
            o[0] = f[0]
            continue
        o[0] = f[0] | f[1]
        for j in range(1, w - 1):
            o[j] = f[j - 1] | f[j] | f[j + 1]
        o[w - 1] = f[w - 2] | f[w - 1]
    grew = False
    for i in range(h):
        a, c = across[max(i - 1, 0)], across[min(i + 1, h - 1)]
        b, o = across[i], off[i]
        part = rough[y0 + i, x0 : x0 + w]
        lo = out[y0 + i, x0 : x0 + w]
        for j in range(w):
            v = a[j] | b[j] | c[j]
            o[j] = v
            g = part[j] | v
            grew |= g != lo[j]
            lo[j] = g
    return grew


@njit(
    types.Array(types.float32, 2, "C")(types.Array(u8, 2, "C", readonly=True), types.int64),
    cache=True,
)
def _clear_blocks(mask, k):  # pragma: no cover - compiled
    """1.0 for each ``k`` x ``k`` block of ``mask`` with no pixel set, else 0.0 (float32):
    where ``cv2.resize``'s area mean of the block is 0. Each block row's ``k`` rows are
    OR-ed whole first (vectorised), then each ``k`` columns."""
    h, w = mask.shape[0] // k, mask.shape[1] // k
    out = np.empty((h, w), np.float32)
    rows = np.empty(w * k, np.uint8)
    for i in range(h):
        rows[:] = 0
        for r in range(k):
            src = mask[i * k + r]
            for x in range(w * k):
                rows[x] |= src[x]
        o = out[i]
        if k == 4:  # (a block's four columns one word: without a branch, vectorised)
            words = rows.view(np.uint32)
            for j in range(w):
                o[j] = np.float32(words[j] == 0)
            continue
        for j in range(w):
            set_ = np.uint8(0)
            for t in range(k):
                set_ |= rows[j * k + t]
            o[j] = 0.0 if set_ else 1.0
    return out


_F4C = types.Array(types.float32, 2, "C", readonly=True)


@njit(types.Tuple((types.Array(_F32, 2, "C"), types.boolean))(_F4C, _F4C), cache=True)
def _light_of(num, den):  # pragma: no cover - compiled
    """``np.maximum(num / np.maximum(den, 1e-6), 1.0)`` of the float32 blurs in float32,
    step for step, in one pass; and whether any ``den`` is below 1e-3 (a place the blur
    found no belt near)."""
    h, w = num.shape
    out = np.empty((h, w), np.float32)
    floor, one, weak = np.float32(1e-6), np.float32(1.0), np.float32(1e-3)
    any_weak = False
    for i in range(h):
        for j in range(w):
            d = den[i, j]
            out[i, j] = max(num[i, j] / max(d, floor), one)
            any_weak |= d < weak
    return out, any_weak
