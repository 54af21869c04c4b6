"""Drivers, firmware and emulators of the robot controller and the conveyor.

The robot: the CR750-D's real-time external control packet (:mod:`hardware.mxt`), the
PC side of the link (:class:`MelfaLink`), an emulator of the controller
(:class:`MelfaEmulator`), and the MELFA-BASIC program that puts the controller into the
mode (``hardware/melfa_program/TWINCELL.prg``)."""

from hardware.melfa import LinkLostError, LinkStats, MelfaLink
from hardware.melfa_emulator import EmulatorFaults, MelfaEmulator
from hardware.mxt import PACKET_SIZE, MxtPacket, PacketError

__all__ = [
    "PACKET_SIZE",
    "EmulatorFaults",
    "LinkLostError",
    "LinkStats",
    "MelfaEmulator",
    "MelfaLink",
    "MxtPacket",
    "PacketError",
]
