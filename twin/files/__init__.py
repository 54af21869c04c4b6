"""The TOML layer: scene, robot and part files read strictly (an unknown key or a wrong
unit names the file and the key) into frozen dataclasses."""

from twin.files.camera import CameraSettings, VisionSettings
from twin.files.drives import DriveSettings
from twin.files.part import Part, load_part
from twin.files.robot import LinkMasses, RobotDescription, load_robot
from twin.files.scene import ControlSettings, Scene, Segment, load_scene
from twin.files.tables import CellSettings, DivergenceSettings, PlacedPart
from twin.files.toml import DataFileError, Table, read_toml

__all__ = [
    "CameraSettings",
    "CellSettings",
    "ControlSettings",
    "DataFileError",
    "DivergenceSettings",
    "DriveSettings",
    "LinkMasses",
    "Part",
    "PlacedPart",
    "RobotDescription",
    "Scene",
    "Segment",
    "Table",
    "VisionSettings",
    "load_part",
    "load_robot",
    "load_scene",
    "read_toml",
]
