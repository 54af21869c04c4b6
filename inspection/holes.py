"""A seen part's holes against its drawing's: each drawing hole matched to the seen hole
whose centre lies in it (within the tolerance), its centre's offset and its profile
deviation taken as the outline's is (:func:`inspection.deviation.profile_deviation`), and
the seen holes the drawing does not have. Judged in the drawing's frame, after the outline
placed the part: a hole's place is judged against the outline, its datum.

The deviation's sign is the part's, as for the outline: positive where there is material
over the profile (the hole's edge inside the drawing's hole: a hole too small or moved
over it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from inspection.deviation import Deviation, profile_deviation
from inspection.register import DrawingSamples

__all__ = ["HoleInspection", "inspect_holes"]


@dataclass(frozen=True)
class HoleInspection:
    """One of the drawing's holes on the seen part.

    Attributes:
        index: Which of the drawing's holes (1: its first).
        centre_m: The drawing hole's centre (its area's centroid), drawing frame [m].
        size_m: Its size: the diameter of a circle of its area [m].
        found: A seen hole's centre lies in it (within the tolerance).
        offset_m: The seen hole's centre less the drawing's [m]; None when not found.
        max_m: The largest |deviation| [m], signed (+: material over the profile);
            at_xy_m: where, drawing frame [m]; rms_m: over the drawing's samples [m].
            None when not found.
        deviation: The profile along the hole; None when not found.
        ok: Found, and every deviation within +-tolerance/2.
    """

    index: int
    centre_m: tuple[float, float]
    size_m: float
    found: bool
    offset_m: tuple[float, float] | None
    max_m: float | None
    at_xy_m: tuple[float, float] | None
    rms_m: float | None
    deviation: Deviation | None
    ok: bool

    def words(self) -> str:
        """The hole's finding in words."""
        where = (
            f"hole {self.index} (at {self.centre_m[0] * 1e3:.2f}, {self.centre_m[1] * 1e3:.2f} mm, "
            f"{self.size_m * 1e3:.2f} mm across)"
        )
        if not self.found:
            return f"{where}: missing"
        assert self.offset_m is not None and self.max_m is not None and self.at_xy_m is not None
        return (
            f"{where}: seen {math.hypot(*self.offset_m) * 1e3:.3f} mm off "
            f"({self.offset_m[0] * 1e3:+.3f}, {self.offset_m[1] * 1e3:+.3f} mm), its profile "
            f"{self.max_m * 1e3:+.3f} mm at ({self.at_xy_m[0] * 1e3:.2f}, "
            f"{self.at_xy_m[1] * 1e3:.2f}) mm"
        )

    def summary(self) -> dict[str, object]:
        def mm(v):
            return None if v is None else round(v * 1e3, 4)

        return {
            "hole": self.index,
            "centre_mm": [round(v * 1e3, 3) for v in self.centre_m],
            "size_mm": round(self.size_m * 1e3, 3),
            "found": self.found,
            "offset_mm": None if self.offset_m is None else [mm(v) for v in self.offset_m],
            "profile_max_mm": mm(self.max_m),
            "profile_rms_mm": mm(self.rms_m),
            "at_xy_mm": None if self.at_xy_m is None else [round(v * 1e3, 3) for v in self.at_xy_m],
            "verdict": "pass" if self.ok else "fail",
        }


def _centroid(ring: np.ndarray) -> np.ndarray:
    c = Polygon(ring).centroid
    return np.array([c.x, c.y])


def inspect_holes(
    seen_holes: Sequence[np.ndarray],
    drawing_holes: Sequence[DrawingSamples],
    tolerance_m: float,
) -> tuple[tuple[HoleInspection, ...], tuple[tuple[float, float], ...]]:
    """The seen holes (each (M, 2) [m], already in the drawing's frame) against the
    drawing's (their samples): each drawing hole's inspection, and the centres of the
    seen holes no drawing hole took (holes the drawing does not have) [m]."""
    seen = [np.asarray(h, dtype=float)[:, :2] for h in seen_holes if len(h) >= 3]
    centres = [_centroid(h) for h in seen]
    free = set(range(len(seen)))
    out = []
    for k, ds in enumerate(drawing_holes):
        zone = Polygon(ds.a).buffer(0.5 * tolerance_m)
        centre = _centroid(ds.a)
        size = 2.0 * math.sqrt(abs(Polygon(ds.a).area) / math.pi)
        inside = [
            j for j in free if shapely.contains_xy(zone, float(centres[j][0]), float(centres[j][1]))
        ]
        if not inside:
            out.append(HoleInspection(k + 1, tuple(centre), size, False, *([None] * 5), ok=False))
            continue
        j = min(inside, key=lambda i: float(np.hypot(*(centres[i] - centre))))
        free.discard(j)
        dev = profile_deviation(seen[j], ds)
        # (the outline's sign turned over: a hole is the part's outside)
        dev = Deviation(dev.s_m, -dev.dev_m, dev.length_m, dev.of_drawing)
        i = int(np.argmax(np.abs(dev.dev_m)))
        worst = float(dev.dev_m[i])
        seg = int(np.clip(np.searchsorted(ds.s0, dev.s_m[i], side="right") - 1, 0, len(ds.a) - 1))
        frac = (dev.s_m[i] - ds.s0[seg]) / max(float(np.hypot(*ds.d[seg])), 1e-300)
        at = ds.a[seg] + frac * ds.d[seg]
        out.append(
            HoleInspection(
                k + 1,
                (float(centre[0]), float(centre[1])),
                size,
                True,
                (float(centres[j][0] - centre[0]), float(centres[j][1] - centre[1])),
                worst,
                (float(at[0]), float(at[1])),
                float(np.sqrt(np.mean(dev.dev_m[dev.of_drawing] ** 2))),
                dev,
                abs(worst) <= 0.5 * tolerance_m,
            )
        )
    extra = tuple((float(centres[j][0]), float(centres[j][1])) for j in sorted(free))
    return tuple(out), extra
