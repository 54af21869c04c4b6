"""The faults the campaign injects: each fault class, how it is injected into the emulated
robot, the board or the link, and the short campaign's set."""

from __future__ import annotations

import socket
from collections.abc import Callable
from dataclasses import dataclass

from hardware.mxt import MxtPacket, joints_to_dat
from twin.plants.lockstep import LockstepPlant

__all__ = ["Fault", "SHORT"]


@dataclass
class _Injection:
    """What an injection acts on."""

    plant: LockstepPlant

    @property
    def emulator(self):
        return self.plant.robot.emulator

    @property
    def board(self):
        return self.plant.conveyor_device.emulator


def _stranger_datagrams(inj: _Injection) -> None:
    """Ten datagrams to the link from another address: five well-formed packets with
    joints far off, five of garbage."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", 0))
        fake = MxtPacket(command=1, recv_type=8, dat=joints_to_dat([3.0] * 6)).encode()
        for _ in range(5):
            s.sendto(fake, inj.plant.link.local)
            s.sendto(b"\x5a" * 37, inj.plant.link.local)
    finally:
        s.close()


@dataclass(frozen=True)
class Fault:
    """A fault class.

    Attributes:
        name: Its key in faults.json.
        description: What it is, in words.
        device: "robot" or "conveyor": what the scene needs for it.
        inject: Done at the injection period.
        expect: "stop" (caught: the motion ends in a safe stop or the decelerating stop
            of a termination), "ignored" (caught: the run goes on to the path's end, the
            fault counted and without effect), or "tolerated" (either is right: a burst
            of losses the controller may or may not miss cycles for).
    """

    name: str
    description: str
    device: str
    inject: Callable[[_Injection], None]
    expect: str = "stop"


def _set(**faults: object) -> Callable[[_Injection], None]:
    def inject(inj: _Injection) -> None:
        for k, v in faults.items():
            setattr(inj.emulator.faults, k, v)
        inj.emulator.faults.after_packets = 0

    return inject


SHORT = ("lost_burst_10", "stuck_joint", "board_unplugged", "sigterm")
"""The short campaign ``make test`` runs (one point each)."""
