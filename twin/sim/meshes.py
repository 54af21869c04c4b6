"""The twin's visual meshes, made with trimesh: the arm's links, the conveyor's belt, and
each part (its outline extruded)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from control.kinematics import ArmGeometry
from twin.files.part import Part

__all__ = ["BELT_EXTENTS_M", "belt_mesh", "link_meshes", "part_mesh", "write_meshes"]

BELT_EXTENTS_M = (1.2, 0.5, 0.02)
"""The belt drawn under the parts: length along the axis, width, thickness [m]."""


def _segment(p0: tuple[float, ...], p1: tuple[float, ...], radius: float) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, segment=np.array([p0, p1]), sections=24)


def link_meshes(geom: ArmGeometry) -> dict[str, trimesh.Trimesh]:
    """The arm's links as cylinders (a base plate, a ball for the wrist), per URDF link,
    in the link frames of :func:`twin.sim.urdf.arm_urdf` [m]."""
    return {
        "base": trimesh.creation.box(extents=(0.3, 0.3, 0.05)),
        "link1": _segment((0, 0, 0), (0, 0, geom.L1), 0.08),
        "link2": _segment((0, 0, 0), (0, geom.L2, 0), 0.06),
        "link3": _segment((0, 0, 0), (0, geom.L3, geom.d23), 0.05),
        "link4": trimesh.creation.icosphere(radius=0.05),
        "link6": _segment((0, 0, 0), (0, geom.L4, 0), 0.02),
    }


def belt_mesh() -> trimesh.Trimesh:
    """The belt, its top face at z = 0 (where the parts lie)."""
    belt = trimesh.creation.box(extents=BELT_EXTENTS_M)
    belt.apply_translation((0.0, 0.0, -BELT_EXTENTS_M[2] / 2))
    return belt


def part_mesh(part: Part) -> trimesh.Trimesh:
    """The part as a closed mesh: its outline extruded from z = 0 to its thickness."""
    return trimesh.creation.extrude_polygon(part.polygon, part.thickness_m)


def write_meshes(meshes: dict[str, trimesh.Trimesh], folder: Path) -> dict[str, str]:
    """Each mesh as ``folder/NAME.obj``; their paths by name."""
    out = {}
    for name, mesh in meshes.items():
        path = Path(folder) / f"{name}.obj"
        mesh.export(path)
        out[name] = str(path)
    return out
