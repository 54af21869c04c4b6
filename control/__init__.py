"""Pure math of twincell: kinematics, indicators, configuration choice, the relay q7
controller and the program device. No I/O, no PyBullet; imports nothing of the project
but itself."""

# first: drops the compiled kernels cached of older sources (control.kernel_cache)
from control import kernel_cache  # noqa: F401
from control.configuration import ConfigChoice, NoConfigurationError, choose_config
from control.errors import (
    InputError,
    KinematicsError,
    ShoulderSingularityError,
    TwincellError,
    UnreachableError,
    WristSingularityError,
)
from control.ik_batch import BatchIK, ik_batch
from control.indicators import Indicators, Thresholds, indicators, indicators_batch
from control.joint_map import JointMap
from control.kinematics import CONFIGURATIONS, ArmGeometry, Pose, fk, ik, ik_all
from control.limits import JointLimits

__all__ = [
    "CONFIGURATIONS",
    "ArmGeometry",
    "BatchIK",
    "ConfigChoice",
    "Indicators",
    "InputError",
    "JointLimits",
    "JointMap",
    "KinematicsError",
    "NoConfigurationError",
    "Pose",
    "ShoulderSingularityError",
    "Thresholds",
    "TwincellError",
    "UnreachableError",
    "WristSingularityError",
    "choose_config",
    "fk",
    "ik",
    "ik_all",
    "ik_batch",
    "indicators",
    "indicators_batch",
]
