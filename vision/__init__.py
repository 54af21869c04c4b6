"""Camera images of parts to tool paths (OpenCV): part contours, the camera model and
its calibration, and the tool path along a contour. Imports control (its errors and
path types), never twin."""

# first: drops the compiled kernels cached of older sources (vision.kernels)
from vision import kernels  # noqa: F401
from vision.calibration import calibrate_chessboard
from vision.camera import CalibrationError, CameraModel
from vision.contours import (
    ContourSettings,
    NarrowFeatureWarning,
    NoPartError,
    PartContour,
    PartCutError,
    VisionError,
    find_part_contours,
    find_parts,
    part_mask,
)
from vision.plan import PATH_FORMAT, load_path_file, plan_image, write_path_file
from vision.toolpath import ToolPathSettings, tool_path

__all__ = [
    "PATH_FORMAT",
    "CalibrationError",
    "CameraModel",
    "ContourSettings",
    "NarrowFeatureWarning",
    "NoPartError",
    "PartContour",
    "PartCutError",
    "VisionError",
    "calibrate_chessboard",
    "find_part_contours",
    "find_parts",
    "part_mask",
    "ToolPathSettings",
    "load_path_file",
    "plan_image",
    "tool_path",
    "write_path_file",
]
