"""Robot descriptions (``scenes/robots/*.toml``) read into frozen dataclasses."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from control.joint_map import JointMap
from control.kinematics import ArmGeometry
from twin.files.toml import Table, read_toml

__all__ = ["LinkMasses", "RobotDescription", "load_robot"]


@dataclass(frozen=True)
class LinkMasses:
    """Masses and inertias of link1..link6 for the twin (the ``[links]`` table).

    Attributes:
        mass_kg: Masses of link1..link6 [kg].
        Js_kg_m2: Inertias about each link's long axis [kg m^2].
        Jn_kg_m2: Inertias about an axis through the centre of mass, across the link.
        load_kg: The tool and its load, a point mass at the TCP [kg].
    """

    mass_kg: tuple[float, ...]
    Js_kg_m2: tuple[float, ...]
    Jn_kg_m2: tuple[float, ...]
    load_kg: float


@dataclass(frozen=True)
class RobotDescription:
    """An arm as data.

    Attributes:
        name: Short name.
        description: One line for people.
        geometry: Link lengths [m].
        q_min_rad, q_max_rad: Joint limits of q1..q6 [rad].
        qd_max_rad_s: Largest joint speeds [rad/s].
        joint_map: Mapping to the controller's joints, for arms with a real controller.
        J_min_rad, J_max_rad: The controller's own joint ranges [rad], if known.
        path: The file it was read from.
        links: Masses and inertias for the twin, None when the file has no ``[links]``.
    """

    name: str
    description: str
    geometry: ArmGeometry
    q_min_rad: tuple[float, ...]
    q_max_rad: tuple[float, ...]
    qd_max_rad_s: tuple[float, ...]
    joint_map: JointMap | None
    J_min_rad: tuple[float, ...] | None
    J_max_rad: tuple[float, ...] | None
    path: Path
    links: LinkMasses | None = None


def load_robot(path: Path) -> RobotDescription:
    """Read a robot description; :class:`DataFileError` names any bad key."""
    path = Path(path)
    top = Table(path, read_toml(path))
    name = top.string("name")
    description = top.string("description", "")

    g = top.table("geometry")
    try:
        geometry = ArmGeometry(
            L1=g.number("L1_m"),
            L2=g.number("L2_m", positive=True),
            L3=g.number("L3_m", positive=True),
            L4=g.number("L4_m"),
            d23=g.number("d23_m", 0.0),
        )
    except ValueError as e:
        raise g.error("", str(e)) from e
    g.done()

    lim = top.table("limits")
    q_min, q_max = lim.angles("q_min", 6), lim.angles("q_max", 6)
    for i, (lo, hi) in enumerate(zip(q_min, q_max, strict=True), start=1):
        if hi <= lo:
            raise lim.error(
                "q_max", f"q{i}: upper limit {math.degrees(hi)} deg is not above the lower"
            )
    lim.done()

    sp = top.table("speed")
    qd_max = sp.angles("qd_max", 6, per_second=True)
    if any(v <= 0 for v in qd_max):
        raise sp.error("qd_max_deg_s", "expected positive speeds")
    sp.done()

    joint_map = J_min = J_max = None
    ctrl = top.table("controller", required=False)
    if ctrl is not None:
        signs = ctrl.numbers("joint_sign", 6)
        if any(s not in (-1.0, 1.0) for s in signs):
            raise ctrl.error("joint_sign", f"expected six values of 1 or -1, got {signs}")
        joint_map = JointMap(
            sign=tuple(int(s) for s in signs),
            offset_rad=tuple(ctrl.angles("joint_offset", 6)),
            base_rz_rad=math.radians(ctrl.number("base_rz_deg", 0.0)),
        )
        J_min, J_max = tuple(ctrl.angles("J_min", 6)), tuple(ctrl.angles("J_max", 6))
        ctrl.done()
    links = None
    lk = top.table("links", required=False)
    if lk is not None:
        values = {}
        for key in ("mass_kg", "Js_kg_m2", "Jn_kg_m2"):
            values[key] = tuple(lk.numbers(key, 6))
            if any(v <= 0 for v in values[key]):
                raise lk.error(key, "expected six positive numbers")
        load = lk.number("load_kg", 0.0)
        if load < 0:
            raise lk.error("load_kg", "expected a non-negative mass")
        links = LinkMasses(values["mass_kg"], values["Js_kg_m2"], values["Jn_kg_m2"], load)
        lk.done()
    top.done()
    return RobotDescription(
        name=name,
        description=description,
        geometry=geometry,
        q_min_rad=tuple(q_min),
        q_max_rad=tuple(q_max),
        qd_max_rad_s=tuple(qd_max),
        joint_map=joint_map,
        J_min_rad=J_min,
        J_max_rad=J_max,
        path=path,
        links=links,
    )
