"""The physical side of a run, behind one :class:`Plant` protocol: the twin alone
(:class:`TwinPlant`), the kinematic stand-in (:class:`KinematicPlant`), and the real
devices in lockstep with the twin (:class:`LockstepPlant`, with its divergence monitor
and the move to the path's start). The devices themselves come from the registry in
:mod:`hardware.devices`, through :mod:`twin.plants.devices`."""

from twin.plants.base import Plant
from twin.plants.devices import belt_model, open_scene_conveyor, open_scene_robot, robot_emulation
from twin.plants.kinematic import KinematicPlant
from twin.plants.lockstep import LockstepPlant
from twin.plants.monitor import DivergenceMonitor
from twin.plants.start import StartError
from twin.plants.twin import TwinPlant

__all__ = [
    "DivergenceMonitor",
    "KinematicPlant",
    "LockstepPlant",
    "Plant",
    "StartError",
    "TwinPlant",
    "belt_model",
    "open_scene_conveyor",
    "open_scene_robot",
    "robot_emulation",
]
