"""Drivers, firmware and emulators of the robot controller and the conveyor.

The robot: the CR750-D's real-time external control packet (:mod:`hardware.mxt`), the
PC side of the link (:class:`MelfaLink`), an emulator of the controller
(:class:`MelfaEmulator`), and the MELFA-BASIC program that puts the controller into the
mode (``hardware/melfa_program/TWINCELL.prg``).

The conveyor: the Arduino Nano's firmware (``hardware/conveyor_firmware/``, its protocol
in ``protocol.md`` there), the PC side (:class:`ConveyorLink`), and the firmware on an
emulated board (:class:`ConveyorEmulator`, ``hardware/conveyor_sim/``).

Both are opened by URI through the registry (:func:`open_robot`, :func:`open_conveyor`);
loops that hold a device's period run under :func:`enter_realtime`."""

from hardware.conveyor import (
    ConveyorError,
    ConveyorFaultError,
    ConveyorLink,
    ConveyorLostError,
    ConveyorResetError,
    ConveyorStats,
)
from hardware.conveyor_drive import ConveyorDrive, load_conveyor_drive
from hardware.conveyor_emulator import BeltModel, BeltTruth, ConveyorEmulator
from hardware.conveyor_protocol import BoardState, ProtocolError
from hardware.devices import (
    Device,
    DeviceURIError,
    RobotEmulation,
    open_conveyor,
    open_robot,
    parse_melfa_uri,
    parse_serial_uri,
)
from hardware.melfa import LinkLostError, LinkStats, MelfaLink
from hardware.melfa_emulator import EmulatorFaults, MelfaEmulator
from hardware.mxt import PACKET_SIZE, MxtPacket, PacketError
from hardware.realtime import RealtimeState, enter_realtime, leave_realtime

__all__ = [
    "PACKET_SIZE",
    "BeltModel",
    "BeltTruth",
    "BoardState",
    "ConveyorEmulator",
    "ConveyorDrive",
    "ConveyorError",
    "ConveyorFaultError",
    "ConveyorLink",
    "ConveyorLostError",
    "ConveyorResetError",
    "ConveyorStats",
    "Device",
    "DeviceURIError",
    "EmulatorFaults",
    "LinkLostError",
    "LinkStats",
    "MelfaEmulator",
    "MelfaLink",
    "MxtPacket",
    "PacketError",
    "ProtocolError",
    "RealtimeState",
    "RobotEmulation",
    "enter_realtime",
    "load_conveyor_drive",
    "leave_realtime",
    "open_conveyor",
    "open_robot",
    "parse_melfa_uri",
    "parse_serial_uri",
]
