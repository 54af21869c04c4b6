"""A part's drawing in a scene: the DXF a part is checked against (``[[part]] drawing``,
or the ``[drawing]`` a part file imported from a DXF records), the profile tolerance
and what to do with a part that does not match (:class:`PartCheck`); and a part made
from a drawing alone (``[[part]] drawing`` without ``file``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drawings import Drawing, DrawingError, read_dxf
from twin.files.part import Part
from twin.files.toml import Table

__all__ = ["MISMATCH_ACTIONS", "PROFILE_MODES", "PartCheck", "load_check", "part_from_drawing"]

PROFILE_MODES = ("best_fit", "located")
"""How a part's profile is judged: best-fitted to its drawing first (no datums), or where
the scene put it (the fixture's datums)."""

MISMATCH_ACTIONS = ("skip", "run")
"""What a part that does not match its drawing gets: left (its path not run; the next part
waits), or its path run all the same."""

PROFILE_TOLERANCE_MM = 1.0
"""The default profile tolerance (the zone's width: +-0.5 mm) [mm], ours: over the default
job's camera's own worst edge (its contour against the true outline: 0.21 mm on the
cover, 0.33 mm at the L plate's sharp corners, which the picture rounds; measured), and
under what a wrong part shows (a 1 mm notch, a part 2 % larger: 1 mm or more)."""


@dataclass(frozen=True)
class PartCheck:
    """A placed part's drawing and how it is judged.

    Attributes:
        drawing: The drawing, flattened (:class:`drawings.Drawing`).
        tolerance_m: The profile tolerance, the zone's whole width [m].
        mode: One of :data:`PROFILE_MODES`.
        on_mismatch: One of :data:`MISMATCH_ACTIONS`.
    """

    drawing: Drawing
    tolerance_m: float
    mode: str = "best_fit"
    on_mismatch: str = "skip"

    def entity_of_vertex(self) -> list[str]:
        d = self.drawing
        return [d.entity_names[i] for i in d.outline_entities]


_READ: dict[tuple, Drawing] = {}  # drawings read, by file, its time, layer and units


def _drawing(t: Table, key: str, file: Path, layer: str | None, units: str | None) -> Drawing:
    if not file.is_file():
        raise t.error(key, f"no drawing at {file}")
    stat = file.stat()
    k = (file, stat.st_mtime_ns, stat.st_size, layer, units)
    if k not in _READ:
        try:
            _READ[k] = read_dxf(file, layer=layer, units=units)
        except DrawingError as e:
            raise t.error(key, str(e)) from e
    return _READ[k]


def load_check(pt: Table, folder: Path, part: Part | None) -> PartCheck | None:
    """A ``[[part]]`` table's drawing keys (``drawing``, ``drawing_layer``,
    ``drawing_units``, ``profile_tolerance_mm``, ``profile_mode``, ``on_mismatch``):
    the drawing it names, else the one its part file was imported from; None without
    either."""
    if pt.has("drawing"):
        file = (folder / pt.string("drawing")).resolve()
        layer = pt.string("drawing_layer") if pt.has("drawing_layer") else None
        units = pt.string("drawing_units") if pt.has("drawing_units") else None
        drawing = _drawing(pt, "drawing", file, layer, units)
    elif part is not None and part.drawing is not None:
        src = part.drawing
        drawing = _drawing(pt, "file", src.file, src.layer, src.units)
        if drawing.sha256 != src.sha256:
            raise pt.error(
                "file",
                f"{part.path.name} was imported from {src.file.name}, which has changed since "
                f"(its sha256 {drawing.sha256[:12]}..., imported {src.sha256[:12]}...); import "
                "it again: twincell part import",
            )
    else:
        for key in ("profile_tolerance_mm", "profile_mode", "on_mismatch"):
            if pt.has(key):
                raise pt.error(key, "a part is judged against a drawing: give drawing = ...")
        return None
    tol = pt.number("profile_tolerance_mm", PROFILE_TOLERANCE_MM, positive=True)
    mode = pt.string("profile_mode", "best_fit")
    if mode not in PROFILE_MODES:
        raise pt.error("profile_mode", f"expected one of {', '.join(PROFILE_MODES)}, got {mode!r}")
    action = pt.string("on_mismatch", "skip")
    if action not in MISMATCH_ACTIONS:
        raise pt.error(
            "on_mismatch", f"expected one of {', '.join(MISMATCH_ACTIONS)}, got {action!r}"
        )
    return PartCheck(drawing, tol / 1000.0, mode, action)


def part_from_drawing(pt: Table, folder: Path) -> Part:
    """The part a ``[[part]]`` with a ``drawing`` and no ``file`` makes: the drawing's
    outline and holes, ``thickness_m`` (required), ``mass_kg`` and ``colour``."""
    file = (folder / pt.string("drawing")).resolve()
    layer = pt.string("drawing_layer") if pt.has("drawing_layer") else None
    units = pt.string("drawing_units") if pt.has("drawing_units") else None
    d = _drawing(pt, "drawing", file, layer, units)
    if not pt.has("thickness_m"):
        raise pt.error("thickness_m", "a part made from its drawing alone needs its thickness")
    return Part(
        name=file.stem,
        description=f"from its drawing {file.name}",
        thickness_m=pt.number("thickness_m", positive=True),
        outline_m=np.asarray(d.outline_m),
        holes_m=tuple(np.asarray(h) for h in d.holes_m),
        mass_kg=pt.number("mass_kg", 0.5, positive=True),
        colour=tuple(pt.numbers("colour", 4, [0.85, 0.45, 0.1, 1.0])),
        path=file,
    )
