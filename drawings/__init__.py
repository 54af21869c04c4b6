"""Parts' drawings: a DXF file read with ezdxf into the part's outline and holes, in
metres, within a chord tolerance of its true curves. Imports control (its errors), never
twin, vision or hardware."""

from drawings.dxf import CHORD_MM, JOIN_MM, UNITS_M, Drawing, read_dxf
from drawings.errors import DrawingError

__all__ = ["CHORD_MM", "JOIN_MM", "UNITS_M", "Drawing", "DrawingError", "read_dxf"]
