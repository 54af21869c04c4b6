"""The scene's devices from the registry (:mod:`hardware.devices`): what an emulator of
the scene's robot or belt needs, taken from the scene, so the emulated and the twin's
numbers agree."""

from __future__ import annotations

from control.errors import TwincellError
from hardware.conveyor import ConveyorLink
from hardware.conveyor_drive import load_conveyor_drive
from hardware.conveyor_emulator import BeltModel
from hardware.devices import Device, RobotEmulation, open_conveyor, open_robot
from hardware.melfa import MelfaLink
from twin.files.scene import Scene

__all__ = ["belt_model", "open_scene_conveyor", "open_scene_robot", "robot_emulation"]


def robot_emulation(scene: Scene) -> RobotEmulation:
    """The scene's robot's controller (its joint ranges and speeds), the arm standing at
    the middle of the model's joint limits."""
    robot = scene.robot
    if robot.joint_map is None or robot.J_min_rad is None:
        raise TwincellError(f"{robot.path}: no [controller] table to emulate")
    q_home = [0.5 * (lo + hi) for lo, hi in zip(robot.q_min_rad, robot.q_max_rad, strict=True)]
    J_home = robot.joint_map.to_controller(q_home).tolist()
    return RobotEmulation(J_home, robot.J_min_rad, robot.J_max_rad, robot.qd_max_rad_s)


def _require_conveyor(scene: Scene) -> None:
    if scene.axis.kind != "conveyor":
        raise TwincellError(
            f"{scene.name}: its redundant axis is a {scene.axis.kind}, not a conveyor"
        )


def belt_model(scene: Scene) -> BeltModel:
    """The emulated conveyor's drive with the twin's q7 numbers (so the two can agree):
    the scene's conveyor drive file where it names one, else its [drives] q7 entries at
    the default drive's supply."""
    _require_conveyor(scene)
    if scene.twin is None:
        raise TwincellError(f"{scene.path}: the emulated belt needs the scene's [drives]")
    mass = scene.twin.axis_mass_kg
    if scene.twin.q7_drive is not None:
        return BeltModel.from_drive(scene.twin.q7_drive, mass)
    d = scene.twin.drives
    return BeltModel.from_drive(
        load_conveyor_drive(),
        mass,
        R_ohm=d.R_ohm[6],
        L_H=d.L_H[6],
        K_M_Nm_A=d.K_M_Nm_A[6],
        K_w_Vs_rad=d.K_w_Vs_rad[6],
        J_E_kg_m2=d.J_E_kg_m2[6],
        gear_ratio=d.gear_ratio,
        radius_m=d.axis_radius_m,
        viscous_N_s_m=d.viscous[6],
        coulomb_N=d.coulomb[6],
    )


def open_scene_robot(scene: Scene, uri: str) -> Device[MelfaLink]:
    """The robot ``uri`` names (``emulator``: one of the scene's robot)."""
    emulation = robot_emulation(scene) if uri == "emulator" else None
    return open_robot(uri, scene.control.dt_s, emulation)


def open_scene_conveyor(scene: Scene, uri: str, clear_faults: bool = False) -> Device[ConveyorLink]:
    """The conveyor board ``uri`` names (``emulator``: the firmware on an emulated board
    driving the scene's belt, in real time); a board whose firmware was built for another
    drum or encoder than the scene's belt is refused when it boots. ``clear_faults``: see
    :class:`ConveyorLink`."""
    _require_conveyor(scene)
    belt = belt_model(scene)
    homing = scene.lockstep is not None and scene.lockstep.belt_home_q7_m is not None
    return open_conveyor(
        uri,
        scene.control.dt_s,
        belt if uri == "emulator" else None,
        drum=(belt.radius_m, belt.counts_per_rev),
        clear_faults=clear_faults,
        # the emulated board's switch: 5 cm on the -q7 side of where its belt powers on
        emulated_home_x_m=-0.05 if homing else None,
        # (belt_model has refused a scene without [drives])
        reversal_min_s=(scene.twin.q7_drive or load_conveyor_drive()).reversal_min_s,
    )
