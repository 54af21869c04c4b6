"""The cell as the recording process needs it, in plain numbers (it imports neither the
scene's readers, nor the compiled core, nor PyBullet, so it starts in a fraction of the
time): the arm's chain, the axis, the parts, the camera, the meshes to draw, the CSV's
columns. Made in the case's process from the scene."""

from __future__ import annotations

import array

import numpy as np

from twin.recording.frames import CellModel
from twin.runfolder.layout import CSV_COLUMNS
from twin.sim.cell import HIDDEN_Z_M
from twin.sim.meshes import belt_mesh, link_meshes, part_mesh
from twin.sim.urdf import ARM_LINKS, arm_joints

__all__ = ["cell_model"]


def cell_model(scene) -> CellModel:
    """The scene's cell as :class:`twin.recording.frames.CellModel` says."""
    geom, axis = scene.robot.geometry, scene.axis
    joints = tuple(
        (ARM_LINKS[i], ARM_LINKS[i + 1], tuple(map(float, origin)), tuple(map(float, ax)))
        for i, (_, origin, ax) in enumerate(arm_joints(geom))
    )
    rail = axis.kind == "rail"
    meshes = [
        (name, f"arm/{name}", _corners(mesh), _GREY) for name, mesh in link_meshes(geom).items()
    ]
    if not rail:
        belt = belt_mesh()
        if scene.parts:  # the conveyor's frame sits at the first part's place
            belt.apply_translation(np.asarray(scene.parts[0].position_m, dtype=float))
        meshes.append(("belt", "belt", _corners(belt), _DARK))
    for i, placed in enumerate(scene.parts):
        colour = tuple(float(v) for v in placed.part.colour)
        meshes.append((f"part{i + 1}", f"part/{i + 1}", _corners(part_mesh(placed.part)), colour))
    camera = None
    if scene.camera is not None:
        m = scene.camera.model()
        camera = (
            _rows(m.R_cell_cam),
            tuple(float(v) for v in np.ravel(m.p_cell_cam_m)),
            _rows(m.K),
            tuple(float(v) for v in np.ravel(m.dist)),
            (int(m.size_px[0]), int(m.size_px[1])),
        )
    return CellModel(
        joints=joints,
        rail=rail,
        direction=tuple(float(v) for v in axis.direction),
        p_path=tuple(float(v) for v in axis.p_base_path_m),
        R_path=_rows(axis.R_base_path),
        parts=tuple(
            (f"part{i + 1}", tuple(float(v) for v in p.position_m), float(p.yaw_rad))
            for i, p in enumerate(scene.parts)
        ),
        camera=camera,
        meshes=tuple(meshes),
        columns=tuple(CSV_COLUMNS),
        hidden_z_m=HIDDEN_Z_M,
    )


def _corners(mesh) -> tuple[array.array, array.array]:
    """A mesh as its vertices x y z each (float32: what a viewer draws) and its
    triangles' vertex indices, three each (the process's start is quicker the smaller
    what it is handed)."""
    return (
        array.array("f", np.asarray(mesh.vertices, dtype=np.float32).ravel().tobytes()),
        array.array("i", np.asarray(mesh.faces, dtype=np.int32).ravel().tobytes()),
    )


def _rows(matrix) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(matrix, dtype=float))


_GREY = (0.6, 0.6, 0.65, 1.0)
_DARK = (0.15, 0.15, 0.15, 1.0)
