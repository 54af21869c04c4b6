"""URDF of the arm generated from its description, so PyBullet's kinematics equal
:func:`control.kinematics.fk` exactly (SPEC section 2).

The joint frames at q = 0 are all parallel to the base frame: joint 1 about z' at the
base, joints 2 and 3 about x' (the joint-2 axis e2 at q1 = 0), joint 4 about y' (the
wrist axis f), joint 5 about z' (e5 = n at q4 = 0), joint 6 about y' (a). The tool link
"tcp" sits L4 along a from the wrist centre, its y axis is a and its z axis is b.
"""

from __future__ import annotations

from dataclasses import dataclass

from control.kinematics import ArmGeometry

__all__ = ["LinkInertia", "arm_urdf"]


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], centre of mass in the link frame [m] and principal inertias [kg m^2]."""

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float]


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
    links = ["base", "link1", "link2", "link3", "link4", "link5", "link6", "tcp"]
    joints = [
        ("q1", (0.0, 0.0, 0.0), "0 0 1"),
        ("q2", (0.0, 0.0, geom.L1), "1 0 0"),
        ("q3", (0.0, geom.L2, 0.0), "1 0 0"),
        ("q4", (0.0, geom.L3, geom.d23), "0 1 0"),
        ("q5", (0.0, 0.0, 0.0), "0 0 1"),
        ("q6", (0.0, 0.0, 0.0), "0 1 0"),
        ("tcp_fixed", (0.0, geom.L4, 0.0), ""),
    ]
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
