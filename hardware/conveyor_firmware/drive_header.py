"""Writes the firmware's drive.h from a conveyor drive file (the Makefile runs it):
``python drive_header.py scenes/drives/conveyor_belt.toml > drive.h``."""

import sys
from pathlib import Path

from hardware.conveyor_drive import firmware_header, load_conveyor_drive

if __name__ == "__main__":
    print(firmware_header(load_conveyor_drive(Path(sys.argv[1]))), end="")
