"""URDF of the arm generated from its description, so PyBullet's kinematics equal
:func:`control.kinematics.fk` exactly (SPEC section 2), its links' inertias from the robot
file, and the conveyor's URDF (a belt on a prismatic joint).

The joint frames at q = 0 are all parallel to the base frame: joint 1 about z' at the
base, joints 2 and 3 about x' (the joint-2 axis e2 at q1 = 0), joint 4 about y' (the
wrist axis f), joint 5 about z' (e5 = n at q4 = 0), joint 6 about y' (a). The tool link
"tcp" sits L4 along a from the wrist centre, its y axis is a and its z axis is b.
"""

from __future__ import annotations

from dataclasses import dataclass

from control.kinematics import ArmGeometry
from twin.files.robot import LinkMasses

__all__ = ["ARM_LINKS", "LinkInertia", "arm_joints", "arm_urdf", "conveyor_urdf", "link_inertias"]


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], centre of mass in the link frame [m] and principal inertias [kg m^2]."""

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float]


def link_inertias(geom: ArmGeometry, links: LinkMasses) -> dict[str, LinkInertia]:
    """Per URDF link: mass, centre of mass at the link's middle, principal inertias.

    Link frames are parallel to the base frame at q = 0: link 1's long axis is z', the
    upper arm's and forearm's y', the wrist links sit at the wrist centre.
    """
    m, js, jn = links.mass_kg, links.Js_kg_m2, links.Jn_kg_m2
    out = {
        "link1": LinkInertia(m[0], (0.0, 0.0, geom.L1 / 2), (jn[0], jn[0], js[0])),
        "link2": LinkInertia(m[1], (0.0, geom.L2 / 2, 0.0), (jn[1], js[1], jn[1])),
        "link3": LinkInertia(m[2], (0.0, geom.L3 / 2, geom.d23 / 2), (jn[2], js[2], jn[2])),
        "link4": LinkInertia(m[3], (0.0, 0.0, 0.0), (jn[3], js[3], jn[3])),
        "link5": LinkInertia(m[4], (0.0, 0.0, 0.0), (jn[4], jn[4], js[4])),
        "link6": LinkInertia(m[5], (0.0, 0.0, 0.0), (jn[5], js[5], jn[5])),
    }
    load = max(links.load_kg, 1e-3)
    out["tcp"] = LinkInertia(load, (0.0, 0.0, 0.0), (1e-4, 1e-4, 1e-4))
    return out


_DEFAULT = LinkInertia(0.5, (0.0, 0.0, 0.0), (1e-3, 1e-3, 1e-3))


def _link(name: str, inertia: LinkInertia, mesh: str | None = None) -> str:
    ix, iy, iz = inertia.inertia_kg_m2
    x, y, z = inertia.com_m
    out = (
        f'  <link name="{name}">\n    <inertial>\n      <origin xyz="{x} {y} {z}"/>\n'
        f'      <mass value="{inertia.mass_kg}"/>\n'
        f'      <inertia ixx="{ix}" iyy="{iy}" izz="{iz}" ixy="0" ixz="0" iyz="0"/>\n'
        "    </inertial>\n"
    )
    if mesh:
        out += (
            f'    <visual>\n      <geometry><mesh filename="{mesh}"/></geometry>\n'
            '      <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>\n'
            "    </visual>\n"
        )
    return out + "  </link>\n"


def _joint(
    name: str, parent: str, child: str, xyz: tuple[float, ...], axis: str, kind: str = ""
) -> str:
    kind = kind or ("fixed" if axis == "" else "revolute")
    out = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
    out += f'    <child link="{child}"/>\n    <origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>\n'
    if axis:
        out += f'    <axis xyz="{axis}"/>\n'
        # Wide limits: the joint limits of the method are watched by the event
        # detector, not enforced by the simulator.
        out += '    <limit lower="-100" upper="100" effort="1e6" velocity="1000"/>\n'
    return out + "  </joint>\n"


ARM_LINKS = ("base", "link1", "link2", "link3", "link4", "link5", "link6", "tcp")


def arm_joints(geom: ArmGeometry) -> list[tuple[str, tuple[float, ...], tuple[float, ...]]]:
    """The arm's joints from the base to the tool, each (name, its origin in the parent
    link's frame [m], its axis; the tool's fixed joint has none): the frames are
    parallel at q = 0."""
    return [
        ("q1", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        ("q2", (0.0, 0.0, geom.L1), (1.0, 0.0, 0.0)),
        ("q3", (0.0, geom.L2, 0.0), (1.0, 0.0, 0.0)),
        ("q4", (0.0, geom.L3, geom.d23), (0.0, 1.0, 0.0)),
        ("q5", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        ("q6", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
        ("tcp_fixed", (0.0, geom.L4, 0.0), ()),
    ]


def arm_urdf(
    geom: ArmGeometry,
    name: str = "arm",
    inertias: dict[str, LinkInertia] | None = None,
    meshes: dict[str, str] | None = None,
    rail_axis: tuple[float, float, float] | None = None,
) -> str:
    """The arm as URDF text: links base, link1..link6, tcp; joints q1..q6 and a fixed tcp.

    Args:
        geom: Link lengths [m].
        name: Robot name in the URDF.
        inertias: Per link name, its inertia (default: a small placeholder mass, enough
            for kinematic use; the twin passes the scene's values).
        meshes: Per link name, a visual mesh file.
        rail_axis: When given, a fixed root link ``rail`` and a prismatic joint ``q7``
            along this unit vector carry the base: the arm on a rail.
    """
    inertias = inertias or {}
    meshes = meshes or {}
    links = list(ARM_LINKS)
    joints = [(n, xyz, " ".join(f"{v:g}" for v in axis)) for n, xyz, axis in arm_joints(geom)]
    out = f'<?xml version="1.0"?>\n<robot name="{name}">\n'
    if rail_axis is not None:
        out += _link("rail", inertias.get("rail", _DEFAULT), meshes.get("rail"))
        ax = " ".join(f"{v:.12g}" for v in rail_axis)
        out += _joint("q7", "rail", "base", (0.0, 0.0, 0.0), ax, kind="prismatic")
    for link in links:
        out += _link(link, inertias.get(link, _DEFAULT), meshes.get(link))
    for (jname, xyz, axis), parent, child in zip(joints, links[:-1], links[1:], strict=True):
        out += _joint(jname, parent, child, xyz, axis)
    return out + "</robot>\n"


def conveyor_urdf(direction: tuple[float, float, float], mass_kg: float, belt_mesh: str) -> str:
    """The conveyor as URDF text: a fixed ``frame`` and the ``belt`` on a prismatic joint
    ``q7`` along the unit vector ``direction``, of mass ``mass_kg`` (belt and part)."""
    x, y, z = direction
    return (
        '<?xml version="1.0"?>\n<robot name="conveyor">\n'
        '  <link name="frame"><inertial><mass value="0"/>'
        '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>\n'
        f'  <link name="belt"><inertial><mass value="{mass_kg}"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>\n'
        f'    <visual><geometry><mesh filename="{belt_mesh}"/></geometry>'
        '<material name="belt"><color rgba="0.15 0.15 0.15 1"/></material></visual>'
        "</link>\n"
        '  <joint name="q7" type="prismatic"><parent link="frame"/><child link="belt"/>'
        f'<axis xyz="{x} {y} {z}"/>'
        '<limit lower="-100" upper="100" effort="1e6" velocity="1000"/></joint>\n'
        "</robot>\n"
    )
