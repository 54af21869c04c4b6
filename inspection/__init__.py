"""Seen parts against their drawings: the seen contour registered to the drawing (rigid,
in the plane), its profile deviation along the drawing, each hole's place and profile,
and the verdict against a profile tolerance. Pure geometry (numpy, scipy, shapely);
imports control (its errors), never twin, vision or hardware."""

from inspection.holes import HoleInspection, inspect_holes
from inspection.profile import MODES, PROFILE_STEP_M, Deviation, Inspection, inspect
from inspection.register import DrawingSamples, Registration, placed, register

__all__ = [
    "MODES",
    "PROFILE_STEP_M",
    "Deviation",
    "DrawingSamples",
    "HoleInspection",
    "Inspection",
    "Registration",
    "inspect",
    "inspect_holes",
    "placed",
    "register",
]
