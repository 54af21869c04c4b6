"""A seen part's profile deviation from its drawing, and the verdict against a profile
tolerance (ISO 1101's profile of a line: a zone t wide centred on the true profile,
+-t/2; without datums the zone may float, so the part is best-fitted first, ``best_fit``;
with them it is judged where it was put, ``located``).

The deviation is signed, positive where the part is outside its drawing (material over
the profile), and taken both ways so that neither a notch nor a tab hides: the drawing
sampled every :data:`PROFILE_STEP_M` against the seen contour (where the seen part's edge
is, seen from the drawing: a notch), and every seen point against the drawing (a tab, a
burr). Each value is placed along the drawing by its arc length there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from inspection.deviation import PROFILE_STEP_M, Deviation, profile_deviation
from inspection.holes import HoleInspection, inspect_holes
from inspection.register import DrawingSamples, Registration, register

__all__ = ["MODES", "PROFILE_STEP_M", "Deviation", "Inspection", "inspect", "profile_deviation"]

MODES = ("best_fit", "located")


@dataclass(frozen=True)
class Inspection:
    """One seen part against its drawing.

    Attributes:
        mode: ``best_fit`` or ``located``.
        x_m, y_m, yaw_rad: The drawing's pose in the seen frame: registered (best fit),
            or as given (located) [m, rad].
        residual_m: The registration's rms residual [m] (located: the seen points' rms
            distance from the drawing where it was put).
        deviation: The profile along the drawing.
        max_m: The largest |deviation| [m], signed; at_s_m: where along the drawing;
            at_xy_m: there, in the drawing's frame; at_entity: the drawing's entity there.
        rms_m: The deviation's rms over the drawing's samples [m].
        tolerance_m: The profile tolerance (the zone's width) [m].
        ok: Every deviation within +-tolerance/2, every hole of the drawing found and
            within it too, and no hole the drawing does not have.
        holes: The drawing's holes on the seen part (:mod:`inspection.holes`).
        extra_holes_m: The centres of seen holes the drawing does not have, drawing
            frame [m].
    """

    mode: str
    x_m: float
    y_m: float
    yaw_rad: float
    residual_m: float
    deviation: Deviation
    max_m: float
    at_s_m: float
    at_xy_m: tuple[float, float]
    at_entity: str
    rms_m: float
    tolerance_m: float
    ok: bool
    holes: tuple[HoleInspection, ...] = ()
    extra_holes_m: tuple[tuple[float, float], ...] = ()

    @property
    def verdict(self) -> str:
        return "pass" if self.ok else "fail"

    @property
    def outline_ok(self) -> bool:
        return abs(self.max_m) <= 0.5 * self.tolerance_m

    def where(self) -> str:
        """The outline's worst place in words."""
        return (
            f"{self.max_m * 1e3:+.3f} mm at {self.at_s_m * 1e3:.1f} mm along the drawing "
            f"({self.at_xy_m[0] * 1e3:.2f}, {self.at_xy_m[1] * 1e3:.2f}) mm, {self.at_entity}"
        )

    def holes_in_words(self) -> str:
        """The holes in a few words: how many of the drawing's were found, the worst
        profile among them, and the seen ones the drawing does not have."""
        found = [h for h in self.holes if h.found]
        words = f"holes {len(found)} of {len(self.holes)} found"
        if found:
            worst = max(found, key=lambda h: abs(h.max_m or 0.0))
            words += f" (worst profile {(worst.max_m or 0.0) * 1e3:+.3f} mm, hole {worst.index})"
        if self.extra_holes_m:
            words += f", {len(self.extra_holes_m)} not in the drawing"
        return words

    def findings(self) -> list[str]:
        """What is out of tolerance, each in words: the outline, each hole, each hole
        the drawing does not have (empty for a part that passes)."""
        out = [f"its profile {self.where()}"] if not self.outline_ok else []
        out += [h.words() for h in self.holes if not h.ok]
        out += [
            f"a hole the drawing does not have at ({x * 1e3:.2f}, {y * 1e3:.2f}) mm"
            for x, y in self.extra_holes_m
        ]
        return out

    def summary(self) -> dict[str, object]:
        return {
            "mode": self.mode,
            "pose": {
                "x_mm": round(self.x_m * 1e3, 4),
                "y_mm": round(self.y_m * 1e3, 4),
                "yaw_deg": round(math.degrees(self.yaw_rad), 4),
            },
            "residual_mm": round(self.residual_m * 1e3, 4),
            "profile_max_mm": round(self.max_m * 1e3, 4),
            "profile_rms_mm": round(self.rms_m * 1e3, 4),
            "at_s_mm": round(self.at_s_m * 1e3, 2),
            "at_xy_mm": [round(v * 1e3, 3) for v in self.at_xy_m],
            "at_entity": self.at_entity,
            "tolerance_mm": round(self.tolerance_m * 1e3, 4),
            "verdict": self.verdict,
            "holes": [h.summary() for h in self.holes],
            "extra_holes_mm": [[round(v * 1e3, 3) for v in c] for c in self.extra_holes_m],
            "holes_in_words": self.holes_in_words(),
            "findings": self.findings(),
        }


def inspect(
    seen_xy: np.ndarray,
    drawing: DrawingSamples,
    tolerance_m: float,
    mode: str = "best_fit",
    located: tuple[float, float, float] | None = None,
    entity_of_vertex: list[str] | None = None,
    holes: Sequence[DrawingSamples] = (),
    seen_holes: Sequence[np.ndarray] = (),
) -> Inspection:
    """A seen contour (N, 2) [m] against its drawing: registered (``best_fit``) or where
    ``located`` (x, y, yaw) says it was put (with ``best_fit``, if given, the yaw
    preferred among a symmetric part's equal fits), the profile deviation and the verdict
    (``entity_of_vertex``: the drawing's entity each outline vertex starts, for the
    worst place's name). ``holes``: the drawing's holes; ``seen_holes``: the part's seen
    (each (M, 2) [m], the contour's frame), judged where the outline placed the drawing
    (:func:`inspection.holes.inspect_holes`)."""

    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {MODES}")
    seen = np.asarray(seen_xy, dtype=float)[:, :2]
    if mode == "best_fit":
        reg = register(seen, drawing, located[2] if located is not None else 0.0)
    else:
        if located is None:
            raise ValueError("a located inspection needs the pose the part was put at")
        reg = Registration(*located, residual_m=0.0, starts=0, iterations=0)
    q = reg.to_drawing(seen)
    if mode == "located":
        foot, _, _ = drawing.nearest(q)
        reg = Registration(
            reg.x_m, reg.y_m, reg.yaw_rad, float(np.sqrt(np.mean(np.sum((q - foot) ** 2, 1)))), 0, 0
        )
    dev = profile_deviation(q, drawing)
    k = int(np.argmax(np.abs(dev.dev_m)))
    s_at = float(dev.s_m[k])
    seg = int(np.clip(np.searchsorted(drawing.s0, s_at, side="right") - 1, 0, len(drawing.a) - 1))
    frac = (s_at - drawing.s0[seg]) / max(float(np.hypot(*drawing.d[seg])), 1e-300)
    at = drawing.a[seg] + frac * drawing.d[seg]
    rms = float(np.sqrt(np.mean(dev.dev_m[dev.of_drawing] ** 2)))
    worst = float(dev.dev_m[k])
    seen_in = [reg.to_drawing(np.asarray(h, dtype=float)[:, :2]) for h in seen_holes]
    hole_checks, extra = inspect_holes(seen_in, holes, tolerance_m)
    return Inspection(
        mode,
        reg.x_m,
        reg.y_m,
        reg.yaw_rad,
        reg.residual_m,
        dev,
        worst,
        s_at,
        (float(at[0]), float(at[1])),
        entity_of_vertex[seg] if entity_of_vertex is not None else f"segment {seg}",
        rms,
        tolerance_m,
        abs(worst) <= 0.5 * tolerance_m and all(h.ok for h in hole_checks) and not extra,
        hole_checks,
        extra,
    )
