"""The cell's digital twin and the orchestration of runs: scene files, the command line."""

from twin.robot import RobotDescription, load_robot
from twin.tomlread import DataFileError

__all__ = ["DataFileError", "RobotDescription", "load_robot"]
