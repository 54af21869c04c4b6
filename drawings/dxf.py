"""A part's drawing read from a DXF file with ezdxf: its outline and holes in metres.

The model space's LINE, ARC, CIRCLE, ELLIPSE, LWPOLYLINE, POLYLINE (with bulges) and
SPLINE entities (on one layer, or all), INSERTs expanded into their blocks' entities with
the INSERT's transform (nested INSERTs too; a CAD program that inserts a block of other
units writes the conversion into the INSERT's scale, so the block's own units are not
applied again: ezdxf's documentation on units), flattened within a chord tolerance
(:mod:`drawings.flatten`) and chained into loops (:mod:`drawings.loops`). Units come from
the header's ``$INSUNITS``; a unitless drawing needs them said. Other entities (text,
dimensions, hatches, points) make no outline and are counted, not read.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drawings.errors import DrawingError
from drawings.flatten import SUPPORTED, FlatEdge, flatten_entity
from drawings.loops import chain_loops, outline_and_holes

__all__ = [
    "CHORD_MM",
    "JOIN_MM",
    "UNITS_M",
    "Drawing",
    "read_dxf",
]

CHORD_MM = 0.002
"""The default chord tolerance: the flattened outline within this of the true one [mm]."""

JOIN_MM = 0.01
"""The default join tolerance: two edges' ends nearer than this meet [mm]."""

UNITS_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254, "ft": 0.3048, "um": 1e-6}
"""Units a drawing may be said to be in, to metres."""

# $INSUNITS codes (the DXF reference) to the names above
_INSUNITS = {1: "in", 2: "ft", 4: "mm", 5: "cm", 6: "m", 13: "um"}
_MAX_DEPTH = 16  # INSERTs within INSERTs


@dataclass(frozen=True)
class Drawing:
    """A part's drawing, flattened.

    Attributes:
        path: The DXF file. sha256: The file's hash (hex).
        units: The units it was read in (a key of :data:`UNITS_M`), and where they came
            from (``units_from``: ``$INSUNITS`` or ``said``).
        layer: The layer read (None: all).
        chord_m: The chord tolerance [m].
        outline_m: The outline (N, 2) [m], counter-clockwise, in the drawing's frame.
        holes_m: The holes, each (M, 2) [m], clockwise.
        outline_entities: The entity each outline vertex's edge came from (N,), an index
            into ``entity_names``.
        entity_names: ``TYPE #handle (layer 'L')`` of the edges.
        skipped: Entity types read past (no outline), with their counts.
    """

    path: Path
    sha256: str
    units: str
    units_from: str
    layer: str | None
    chord_m: float
    outline_m: np.ndarray
    holes_m: tuple[np.ndarray, ...]
    outline_entities: np.ndarray
    entity_names: tuple[str, ...]
    skipped: dict[str, int]

    def summary(self) -> dict[str, object]:
        lo, hi = self.outline_m.min(axis=0), self.outline_m.max(axis=0)
        return {
            "file": self.path.name,
            "sha256": self.sha256,
            "units": self.units,
            "layer": self.layer,
            "size_mm": np.round((hi - lo) * 1e3, 4).tolist(),
            "outline_vertices": len(self.outline_m),
            "holes": len(self.holes_m),
        }


def _edges(doc, msp, layer: str | None, tol: float) -> tuple[list[FlatEdge], Counter]:
    """Every outline-making entity of the model space, INSERTs expanded, flattened."""
    out: list[FlatEdge] = []
    skipped: Counter = Counter()

    def visit(entities, via: str | None, depth: int) -> None:
        for e in entities:
            kind = e.dxftype()
            if kind == "INSERT":
                if depth >= _MAX_DEPTH:
                    raise DrawingError(f"INSERT #{e.dxf.handle}: blocks nested too deep")
                tag = via if via is not None else f"{e.dxf.handle}/{e.dxf.name}"
                try:
                    inner = list(e.virtual_entities())
                except Exception as err:  # ezdxf cannot transform it (a shear, say)
                    raise DrawingError(
                        f"INSERT #{e.dxf.handle} of block {e.dxf.name!r} cannot be expanded: {err}"
                    ) from err
                # the INSERT's layer passes to its block's entities on layer 0 (CAD's rule)
                for v in inner:
                    if v.dxf.get("layer", "0") == "0":
                        v.dxf.layer = e.dxf.layer
                visit(inner, tag, depth + 1)
                continue
            if layer is not None and e.dxf.get("layer", "0") != layer:
                continue
            if kind not in SUPPORTED:
                skipped[kind] += 1
                continue
            edge = flatten_entity(e, tol, None if via is None else via)
            if edge is not None and len(edge.points) >= 1:
                out.append(edge)

    visit(msp, None, 0)
    return out, skipped


def read_dxf(
    path: Path,
    layer: str | None = None,
    units: str | None = None,
    chord_mm: float = CHORD_MM,
    join_mm: float = JOIN_MM,
) -> Drawing:
    """Read a part's drawing.

    Args:
        path: The DXF file.
        layer: Only this layer's entities (None: all layers).
        units: The drawing's units (a key of :data:`UNITS_M`): needed where the header
            does not say (``$INSUNITS`` 0), and must agree with it where it does.
        chord_mm: The chord tolerance [mm]. join_mm: The join tolerance [mm].

    Raises:
        DrawingError: The file cannot be read, its units are unknown, or its outline is
            not one closed loop with holes inside (the message names the entities).
    """
    import ezdxf  # (a dependency of drawings only: loaded when a drawing is read)

    path = Path(path)
    if units is not None and units not in UNITS_M:
        raise DrawingError(f"{path}: unknown units {units!r}; one of {', '.join(UNITS_M)}")
    if chord_mm <= 0.0 or join_mm <= 0.0:
        raise DrawingError(f"{path}: the chord and join tolerances must be positive")
    try:
        data = path.read_bytes()
        doc = ezdxf.readfile(str(path))
    except OSError as e:
        raise DrawingError(f"{path}: cannot read the file ({e.strerror or e})") from e
    except ezdxf.DXFError as e:
        raise DrawingError(f"{path}: not a DXF file ezdxf can read ({e})") from e
    code = int(doc.header.get("$INSUNITS", 0) or 0)
    header = _INSUNITS.get(code)
    if code and header is None:
        raise DrawingError(
            f"{path}: $INSUNITS is {code}, units twincell does not read parts in; "
            f"say the units with --units ({', '.join(UNITS_M)})"
        )
    if header is None and units is None:
        raise DrawingError(
            f"{path}: the drawing is unitless ($INSUNITS 0); say its units with --units "
            f"({', '.join(UNITS_M)})"
        )
    if header is not None and units is not None and units != header:
        raise DrawingError(
            f"{path}: the drawing says it is in {header} ($INSUNITS {code}), not {units}"
        )
    unit = header or units
    scale = UNITS_M[unit]
    tol = chord_mm * 1e-3 / scale
    msp = doc.modelspace()
    if layer is not None and layer not in doc.layers:
        have = ", ".join(sorted(lay.dxf.name for lay in doc.layers))
        raise DrawingError(f"{path}: no layer {layer!r} (the drawing has {have})")
    edges, skipped = _edges(doc, msp, layer, tol)
    try:
        loops = chain_loops(edges, join_mm * 1e-3 / scale, unit)
        outer, holes = outline_and_holes(loops, unit)
    except DrawingError as e:
        raise DrawingError(f"{path}: {e}", e.entities) from e
    return Drawing(
        path=path,
        sha256=hashlib.sha256(data).hexdigest(),
        units=unit,
        units_from="$INSUNITS" if header else "said",
        layer=layer,
        chord_m=chord_mm * 1e-3,
        outline_m=outer.points * scale,
        holes_m=tuple(h.points * scale for h in holes),
        outline_entities=outer.edges.copy(),
        entity_names=outer.names,
        skipped=dict(skipped),
    )
