"""Tool paths: parametric cubic splines through waypoints, with a smoothly interpolated
tool orientation, pre-sampled densely in arc length for fast streaming.

A :class:`SplinePath` grows while a run goes on: each :meth:`SplinePath.append` adds one
segment (a list of waypoints), and everything before it stays exactly as it was, so a
path given whole and the same path appended segment by segment are the same path. A
segment is a cubic spline in chord-length parameter; its start tangent continues the
previous segment's end tangent (C1), its far end is natural, or leaves along the
tangent the waypoints give for it (``Waypoints.end_tangent``: an approach that meets a
contour along it, not diving past it).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import threading
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from control.errors import InputError
from control.stream_core import N_SAMPLE, sample_at

__all__ = [
    "PathEnd",
    "PathSample",
    "PreparedSegment",
    "SplinePath",
    "Waypoints",
    "frame_from_ab",
    "prepare_segment",
]

_TURN_BLEND_M = 0.05  # decay length of the turn-rate correction at joins [m]
_SAMPLE_STEP_M = 2e-4  # arc-length spacing of the stored samples, at most [m]
_ROWS_AT_FIRST = 1 << 15  # the sample array's first size (it doubles when full)
_CHORD_M = 1e-6  # how far the chord between two samples may stray from the spline [m]


def frame_from_ab(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrices with columns (a x b, a, b), shape (..., 3, 3)."""
    return np.stack([np.cross(a, b), a, b], axis=-1)


@dataclass(frozen=True)
class Waypoints:
    """One segment's waypoints, in the path's frame.

    Attributes:
        r: Positions [m], shape (N, 3), N >= 2 (or N >= 1 when continuing a path).
        a: Approach unit vectors, shape (N, 3).
        b: Second tool unit vectors, orthogonal to a, shape (N, 3).
        label: Names of the waypoints (for reports), N strings.
        end_tangent: The direction the segment ends in (3,), or None (a natural end):
            the next segment starts along it.
    """

    r: np.ndarray
    a: np.ndarray
    b: np.ndarray
    label: tuple[str, ...] = ()
    end_tangent: np.ndarray | None = None


class PathSample(NamedTuple):
    """The tool reference at one arc length."""

    r: tuple[float, float, float]
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    s_m: float


def _check_waypoints(w: Waypoints) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r, a, b = (np.asarray(v, dtype=float) for v in (w.r, w.a, w.b))
    for name, v in (("r", r), ("a", a), ("b", b)):
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError(f"waypoints.{name}", f"expected shape (N, 3), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InputError(f"waypoints.{name}", "expected finite values")
    if not (len(r) == len(a) == len(b)):
        raise InputError("waypoints", f"r, a, b lengths differ: {len(r)}, {len(a)}, {len(b)}")
    if np.any(np.abs(np.linalg.norm(a, axis=1) - 1) > 1e-6) or np.any(
        np.abs(np.linalg.norm(b, axis=1) - 1) > 1e-6
    ):
        raise InputError("waypoints.a/b", "expected unit vectors")
    if np.any(np.abs(np.einsum("ij,ij->i", a, b)) > 1e-6):
        raise InputError("waypoints.a/b", "expected a orthogonal to b at every waypoint")
    return r, a, b


class SplinePath:
    """A path that grows by segments; sampled by arc length [m]."""

    def __init__(self) -> None:
        self._length = 0.0
        self._end_tangent: np.ndarray | None = None
        self._end_r: np.ndarray | None = None
        self._end_ab: tuple[np.ndarray, np.ndarray] | None = None
        self._finished = False
        self._segments = 0
        self.revision = 0
        """Counts the path's changes (a segment attached, the path finished): what was
        taken from it at one revision holds until the next."""
        self.labels: list[tuple[str, float]] = []
        """(label, arc length [m]) of every labelled waypoint appended so far."""
        # Flattened samples for fast streaming (pure-Python lists).
        self.s_list: list[float] = []
        self.r_list: list[tuple[float, float, float]] = []
        self.a_list: list[tuple[float, float, float]] = []
        self.b_list: list[tuple[float, float, float]] = []
        self.k_list: list[float] = []
        """The curvature at each sample [1/m]."""
        self._buf = np.empty((_ROWS_AT_FIRST, N_SAMPLE))  # the same samples, one array
        self._n = 0
        self._out = np.empty(N_SAMPLE)

    @property
    def samples(self) -> np.ndarray:
        """The stored samples (n, :data:`control.stream_core.N_SAMPLE`): s [m], r [m],
        a, b (a view: it grows with the path)."""
        return self._buf[: self._n]

    @property
    def length_m(self) -> float:
        """Arc length appended so far [m]."""
        return self._length

    @property
    def finished(self) -> bool:
        """True once :meth:`finish` was called: no more segments will come."""
        return self._finished

    def finish(self) -> None:
        """Declare the path complete (its end is then the end of the motion)."""
        self._finished = True
        self.revision += 1

    @property
    def end_key(self) -> tuple[int, float]:
        """(segments, length [m]) of the end now: which end a segment was prepared on
        (its ``start``'s) without making the whole :class:`PathEnd`."""
        return self._segments, self._length

    def end(self) -> PathEnd:
        """Where the path ends now: what a segment continuing it is prepared from."""
        tail = None
        if len(self.s_list) >= 2:
            tail = tuple((self.s_list[i], self.a_list[i], self.b_list[i]) for i in (-2, -1))
        return PathEnd(
            self._segments, self._length, self._end_r, self._end_tangent, self._end_ab, tail
        )

    def append(self, w: Waypoints) -> None:
        """Add one segment; the first segment needs two waypoints, later ones one or more
        (the previous end is the new segment's first point)."""
        if self._finished:
            raise InputError("path", "the path is finished; no segment can be appended")
        self.attach(prepare_segment(self.end(), w))

    def attach(self, seg: PreparedSegment) -> None:
        """Add a segment made by :func:`prepare_segment` (in any process) from this path's
        present end: a few list extensions, cheap enough for a real-time period."""
        if self._finished:
            raise InputError("path", "the path is finished; no segment can be appended")
        if seg.start.segments != self._segments or seg.start.length_m != self._length:
            raise InputError(
                "path", "the segment was prepared on another end of the path (prepare it again)"
            )
        rows = seg.rows
        if rows is None:
            rows = (
                np.column_stack([seg.s, seg.r, seg.a, seg.b]) if seg.s else np.zeros((0, N_SAMPLE))
            )
        n, m = self._n, len(rows)
        if n + m > len(self._buf):  # (room for twice as many: a copy now and then)
            grown = np.empty((2 * (n + m), N_SAMPLE))
            grown[:n] = self._buf[:n]
            self._buf = grown
        self._buf[n : n + m] = rows
        self._n = n + m
        self.revision += 1
        self.s_list.extend(seg.s)
        self.r_list.extend(seg.r)
        self.a_list.extend(seg.a)
        self.b_list.extend(seg.b)
        self.k_list.extend(seg.kappa)
        self.labels.extend(seg.labels)
        e = seg.end
        self._segments, self._length = e.segments, e.length_m
        self._end_r, self._end_tangent, self._end_ab = e.r, e.tangent, e.ab

    def sample(self, s_m: float, hint: int = 0) -> tuple[PathSample, int]:
        """The reference at arc length ``s_m`` (clamped to what is appended) and the index
        of the sample below it (pass it back as ``hint`` for the next, later, call);
        :func:`control.stream_core.sample_at`."""
        if not self._n:
            raise InputError("path", "the path is empty; append a segment first")
        out = self._out
        i = sample_at(self._buf, self._n, s_m, hint, out)
        s, x, y, z, ax, ay, az, bx, by, bz = out.tolist()
        return PathSample((x, y, z), (ax, ay, az), (bx, by, bz), s), i


@dataclass(frozen=True)
class PathEnd:
    """Where a path ends: all that a segment continuing it is made from (small and
    picklable, so the segment can be prepared in another process).

    Attributes:
        segments: Segments appended so far (with ``length_m``, which end this is).
        length_m: Arc length so far [m].
        r, tangent: The last point [m] and the unit tangent there (None when empty).
        ab: The tool's a and b there.
        tail: (s, a, b) of the last two stored samples (None with fewer).
    """

    segments: int
    length_m: float
    r: np.ndarray | None
    tangent: np.ndarray | None
    ab: tuple[np.ndarray, np.ndarray] | None
    tail: tuple | None


@dataclass(frozen=True)
class PreparedSegment:
    """A segment sampled and ready for :meth:`SplinePath.attach` on the end it was made
    from (``start``); ``end`` is the path's end after it."""

    start: PathEnd
    end: PathEnd
    s: list[float]
    r: list[tuple[float, float, float]]
    a: list[tuple[float, float, float]]
    b: list[tuple[float, float, float]]
    labels: list[tuple[str, float]]
    kappa: list[float] = dataclasses.field(default_factory=list)
    """The path's curvature at each sample [1/m] (what a speed limit round bends needs,
    worked out here, off the loop that attaches the segment)."""
    rows: np.ndarray | None = None
    """The same samples as one array (n, :data:`control.stream_core.N_SAMPLE`): s, r, a,
    b (None: made from the lists when attached)."""


def prepare_segment(end: PathEnd, w: Waypoints) -> PreparedSegment:
    """Sample segment ``w`` as it continues a path that ends at ``end`` (the costly part
    of appending: splines, dense sampling, the orientation's blend)."""
    r, a, b = _check_waypoints(w)
    labels = list(w.label) + [""] * (len(r) - len(w.label))
    if end.r is not None:
        if np.linalg.norm(r[0] - end.r) < 1e-9:
            r, a, b, labels = r[1:], a[1:], b[1:], labels[1:]
        if len(r) == 0:
            raise InputError("waypoints", "the segment adds no new point")
        r = np.vstack([end.r, r])
        a = np.vstack([end.ab[0], a])
        b = np.vstack([end.ab[1], b])
        labels = ["<continued>"] + labels
    elif len(r) < 2:
        raise InputError("waypoints", "the first segment needs at least two waypoints")
    chord = np.linalg.norm(np.diff(r, axis=0), axis=1)
    if np.any(chord < 1e-6):
        raise InputError("waypoints.r", "two consecutive waypoints coincide")
    u = np.concatenate([[0.0], np.cumsum(chord)])
    far: tuple = (2, np.zeros(3))  # natural
    if w.end_tangent is not None:
        t = np.asarray(w.end_tangent, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)) or np.linalg.norm(t) < 1e-9:
            raise InputError("waypoints.end_tangent", f"expected a direction (3,), got {t}")
        far = (1, t / np.linalg.norm(t))
    near: tuple = (1, end.tangent) if end.tangent is not None else (2, np.zeros(3))
    spline = CubicSpline(u, r, bc_type=(near, far))
    rot = Rotation.from_matrix(frame_from_ab(a, b))
    rot_spline = RotationSpline(u, rot)
    # Dense sampling in u, then resampled uniformly in arc length.
    n_dense = max(50, int(u[-1] / (_SAMPLE_STEP_M / 4)))
    ud = np.linspace(0.0, u[-1], n_dense)
    rd = spline(ud)
    sd = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(rd, axis=0), axis=1))])
    seg_len = float(sd[-1])
    s_uniform = _sample_arcs(spline, ud, sd)
    u_at = np.interp(s_uniform, sd, ud)
    r_s = spline(u_at)
    kappa = _curvature(spline, u_at)
    rots = rot_spline(u_at)
    if end.tail is not None:
        rots = _match_turn_rate(end.tail, rots, s_uniform)
    m = rots.as_matrix()
    a_s, b_s = m[:, :, 1], m[:, :, 2]
    offset = end.length_m
    first = 1 if end.r is not None else 0  # the join's sample is the path's last already
    seg_labels = [
        (lab, offset + float(np.interp(uk, ud, sd)))
        for lab, uk in zip(labels, u, strict=True)
        if lab and lab != "<continued>"
    ]
    with _no_gc():  # tens of thousands of small tuples: no collection in between
        s_out = (offset + s_uniform[first:]).tolist()
        r_out = list(map(tuple, r_s[first:].tolist()))
        a_out = list(map(tuple, a_s[first:].tolist()))
        b_out = list(map(tuple, b_s[first:].tolist()))
        k_out = kappa[first:].tolist()
    rows = np.column_stack([offset + s_uniform[first:], r_s[first:], a_s[first:], b_s[first:]])
    tangent = spline(u[-1], 1)
    # the path's last two samples after this segment (the join's from before it)
    last = [(s, a_, b_) for s, a_, b_ in zip(s_out[-2:], a_out[-2:], b_out[-2:], strict=True)]
    if len(last) < 2 and end.tail:
        last = [end.tail[-1], *last]
    tail = tuple(last[-2:]) if len(last) >= 2 else None
    new_end = PathEnd(
        end.segments + 1,
        offset + seg_len,
        r[-1],
        tangent / np.linalg.norm(tangent),
        (a_s[-1], b_s[-1]),
        tail,
    )
    return PreparedSegment(end, new_end, s_out, r_out, a_out, b_out, seg_labels, k_out, rows)


@contextlib.contextmanager
def _no_gc():
    """The cyclic collector off for a block (as it was after it): building many small
    objects at once otherwise starts a collection every 700, each through every object
    a run holds. In the main thread only: the switch is the process's, and a thread
    that turned it back on could do so inside a real-time loop that turned it off."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _curvature(spline: CubicSpline, u: np.ndarray) -> np.ndarray:
    """The spline's curvature at parameters ``u`` [1/m]: |r' x r''| / |r'|^3."""
    d1, d2 = spline(u, 1), spline(u, 2)
    speed = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)
    return np.linalg.norm(np.cross(d1, d2), axis=1) / speed**3


def _sample_arcs(spline: CubicSpline, ud: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Arc lengths to store samples at, from 0 to the end (``sd[-1]``): every
    ``_SAMPLE_STEP_M``, closer where the path bends so that the chords the program device
    streams between samples stay within ``_CHORD_M`` of the spline (h^2 kappa / 8): a
    corner a tenth of a millimetre round gets samples 40 um apart."""
    kappa = _curvature(spline, ud)
    h = np.minimum(_SAMPLE_STEP_M, np.sqrt(8.0 * _CHORD_M / np.maximum(kappa, 1e-12)))
    # samples where the count of steps, the integral of ds / h, passes a whole number
    count = np.concatenate([[0.0], np.cumsum(np.diff(sd) * 0.5 * (1 / h[1:] + 1 / h[:-1]))])
    n = max(1, int(np.ceil(count[-1])))
    return np.interp(np.linspace(0.0, count[-1], n + 1), count, sd)


def _match_turn_rate(tail: tuple, rots: Rotation, s: np.ndarray) -> Rotation:
    """Make the tool's turn rate continuous where a segment joins the path (``tail``:
    the path's last two samples, (s, a, b) each).

    Each segment's rotation spline has its own end conditions, so its turn rate per
    metre at the join differs from the previous segment's end: a kink the drives
    cannot follow. The new segment's orientations are corrected by a rotation
    exp(d(s)), d(s) = dw s exp(-s / lam), with dw the rate mismatch: it leaves the
    join itself unchanged, makes the rate there the previous one, and fades within a
    few lam (the later waypoints keep their orientations to about 1e-3 rad or
    better).
    """
    prev = [frame_from_ab(np.asarray(a), np.asarray(b)) for _, a, b in tail]
    r_prev = Rotation.from_matrix(np.asarray(prev))
    ds_prev = tail[1][0] - tail[0][0]
    w_prev = (r_prev[1] * r_prev[0].inv()).as_rotvec() / ds_prev
    w_new = (rots[1] * rots[0].inv()).as_rotvec() / (s[1] - s[0])
    lam = min(_TURN_BLEND_M, float(s[-1]) / 6.0)
    delta = np.outer(s * np.exp(-s / lam), w_prev - w_new)
    return Rotation.from_rotvec(delta) * rots
