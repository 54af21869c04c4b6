"""A seen part against its drawing, in a run: the camera's contour (the cell frame at the
picture) inspected against the part's drawing (:mod:`inspection`), the drawing placed
where the camera saw the part, and the profile written for the report."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from inspection import DrawingSamples, Inspection, inspect, placed
from twin.files.drawing import PartCheck
from twin.files.tables import PlacedPart

__all__ = ["check_seen_part", "drawing_in_cell", "hole_samples_of", "samples_of", "write_profile"]

_SAMPLES: dict[tuple, DrawingSamples] = {}  # per drawing as read, made once
_HOLES: dict[tuple, tuple[DrawingSamples, ...]] = {}


def _key(check: PartCheck) -> tuple:
    d = check.drawing
    return (d.sha256, d.layer, d.units, d.chord_m, len(d.outline_m))


def samples_of(check: PartCheck) -> DrawingSamples:
    key = _key(check)
    if key not in _SAMPLES:
        _SAMPLES[key] = DrawingSamples(check.drawing.outline_m).prepare()
    return _SAMPLES[key]


def hole_samples_of(check: PartCheck) -> tuple[DrawingSamples, ...]:
    """The drawing's holes sampled (counter-clockwise, as outlines are), made once."""
    key = _key(check)
    if key not in _HOLES:
        _HOLES[key] = tuple(
            DrawingSamples(np.asarray(h)[::-1]).prepare() for h in check.drawing.holes_m
        )
    return _HOLES[key]


def check_seen_part(
    placed_part: PlacedPart,
    contour_m: np.ndarray,
    located_xy_yaw: tuple[float, float, float],
    holes_m: tuple[np.ndarray, ...] = (),
) -> Inspection:
    """The contour seen (N, 2+) [m, cell frame at the picture] against the part's drawing:
    best-fitted (a symmetric part's pose the one nearest the scene's yaw), or judged at
    ``located_xy_yaw`` (where the scene put the part, carried to the picture's q7) as the
    part's check says; ``holes_m``: the holes seen (each (M, 2+) [m], the same frame),
    against the drawing's."""
    check = placed_part.check
    assert check is not None
    return inspect(
        np.asarray(contour_m, dtype=float)[:, :2],
        samples_of(check),
        check.tolerance_m,
        check.mode,
        located_xy_yaw,
        check.entity_of_vertex(),
        hole_samples_of(check),
        tuple(np.asarray(h, dtype=float)[:, :2] for h in holes_m),
    )


def drawing_in_cell(check: PartCheck, pose: dict[str, float]) -> np.ndarray:
    """The drawing's outline (N, 2) [m] at an inspection's pose (its summary's ``pose``,
    in mm and degrees)."""
    return placed(
        check.drawing.outline_m,
        pose["x_mm"] / 1000.0,
        pose["y_mm"] / 1000.0,
        math.radians(pose["yaw_deg"]),
    )


def write_profile(path: Path, result: Inspection) -> None:
    """The profile deviation along the drawing as CSV: s_mm, deviation_mm, of (``drawing``:
    the drawing's sample against the seen edge; ``seen``: a seen point against the
    drawing), loop (``outline``, or ``hole1``, ``hole2``, ...: along that hole, from its
    first vertex; a hole not found has no rows)."""
    loops = [("outline", result.deviation)]
    loops += [(f"hole{h.index}", h.deviation) for h in result.holes if h.deviation is not None]
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"# profile tolerance {result.tolerance_m * 1e3:g} mm ({result.mode})\n")
        f.write("s_mm,deviation_mm,of,loop\n")
        for name, dev in loops:
            for s, d, mine in zip(dev.s_m, dev.dev_m, dev.of_drawing, strict=True):
                f.write(f"{s * 1e3:.3f},{d * 1e3:.4f},{'drawing' if mine else 'seen'},{name}\n")
