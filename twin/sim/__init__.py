"""The PyBullet cell: the arm and the conveyor from URDFs made from the scene, their
meshes, the seven DC-motor drives, and the camera's rendering."""

from twin.sim.cell import Cell, wrap_pi
from twin.sim.drives import CONTROLLER_NAME, Q7_PI_NAME, Drives
from twin.sim.meshes import part_mesh
from twin.sim.urdf import LinkInertia, arm_urdf, conveyor_urdf, link_inertias

__all__ = [
    "CONTROLLER_NAME",
    "Q7_PI_NAME",
    "Cell",
    "Drives",
    "LinkInertia",
    "arm_urdf",
    "conveyor_urdf",
    "link_inertias",
    "part_mesh",
    "wrap_pi",
]
