"""Camera images of parts to tool paths (OpenCV): part contours, the camera model and
its calibration, and the tool path along a contour. Imports control (its errors and
path types), never twin."""

from vision.camera import CalibrationError, CameraModel, calibrate_chessboard
from vision.contours import (
    ContourSettings,
    NoPartError,
    PartCutError,
    VisionError,
    find_part_contours,
    part_mask,
)

__all__ = [
    "CalibrationError",
    "CameraModel",
    "ContourSettings",
    "NoPartError",
    "PartCutError",
    "VisionError",
    "calibrate_chessboard",
    "find_part_contours",
    "part_mask",
]
