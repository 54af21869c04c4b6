"""Part files (``scenes/parts/*.toml``): a flat part as its outline, holes and thickness
(its mesh: :func:`twin.sim.meshes.part_mesh`).

A part file has ``name``, ``description``, ``thickness_m``, ``outline_mm`` (a closed
polygon, the last point not repeated, in the part's own frame: x, y on its bottom face,
z up), optionally ``holes_mm`` (a list of such polygons inside the outline), ``mass_kg``
and ``colour`` (RGBA, 0..1); one imported from a drawing (``twincell part import``) also a
``[drawing]`` table: its ``file`` (beside the part file), ``sha256``, ``units`` and
``layer`` (the part is then checked against the drawing wherever it is placed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

from twin.files.toml import Table, read_toml

__all__ = ["DrawingSource", "Part", "load_part"]


@dataclass(frozen=True)
class DrawingSource:
    """The drawing a part file was imported from.

    Attributes:
        file: The DXF. sha256: Its hash when imported. units: Its units then.
        layer: The layer read (None: all).
    """

    file: Path
    sha256: str
    units: str
    layer: str | None = None


@dataclass(frozen=True)
class Part:
    """A flat part.

    Attributes:
        name: Short name.
        description: One line for people.
        thickness_m: Extrusion height [m].
        outline_m: The outer contour, (N, 2) [m], counter-clockwise.
        holes_m: Inner contours, each (M, 2) [m].
        mass_kg: Its mass [kg].
        colour: RGBA in 0..1.
        path: The file it was read from.
        drawing: The drawing it was imported from, or None.
    """

    name: str
    description: str
    thickness_m: float
    outline_m: np.ndarray
    holes_m: tuple[np.ndarray, ...]
    mass_kg: float
    colour: tuple[float, float, float, float]
    path: Path
    drawing: DrawingSource | None = None

    @property
    def polygon(self) -> Polygon:
        return Polygon(self.outline_m, [h for h in self.holes_m])


def _ring(t: Table, key: str, raw: object) -> np.ndarray:
    arr = np.asarray(raw, dtype=float) if isinstance(raw, list) else np.zeros((0,))
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.all(np.isfinite(arr)):
        raise t.error(key, "expected a list of at least three [x, y] points in mm")
    area2 = float(np.sum(arr[:, 0] * np.roll(arr[:, 1], -1) - np.roll(arr[:, 0], -1) * arr[:, 1]))
    if abs(area2) < 1e-12:
        raise t.error(key, "the polygon has no area")
    ring = arr / 1000.0
    return ring if area2 > 0 else ring[::-1]


def load_part(path: Path) -> Part:
    """Read a part file; :class:`twin.files.toml.DataFileError` names any bad key."""
    path = Path(path)
    top = Table(path, read_toml(path))
    name = top.string("name")
    description = top.string("description", "")
    thickness = top.number("thickness_m", positive=True)
    outline = _ring(top, "outline_mm", top.raw("outline_mm", None))
    holes_raw = top.raw("holes_mm", [])
    if not isinstance(holes_raw, list):
        raise top.error("holes_mm", "expected a list of polygons")
    holes = tuple(
        _ring(top, f"holes_mm[{i}]", h)[::-1] for i, h in enumerate(holes_raw)
    )  # holes clockwise
    mass = top.number("mass_kg", 0.5, positive=True)
    colour = top.numbers("colour", 4, [0.85, 0.45, 0.1, 1.0])
    drawing = None
    dt = top.table("drawing", required=False)
    if dt is not None:
        drawing = DrawingSource(
            (path.parent / dt.string("file")).resolve(),
            dt.string("sha256"),
            dt.string("units"),
            dt.string("layer") if dt.has("layer") else None,
        )
        dt.done()
    top.done()
    part = Part(name, description, thickness, outline, holes, mass, tuple(colour), path, drawing)
    poly = part.polygon
    if not poly.is_valid:
        raise top.error("outline_mm", "the outline crosses itself or a hole leaves it")
    return part
