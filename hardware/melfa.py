"""The PC side of the CR750-D's real-time external control (SPEC section 8): one MXT
packet each way per controller period, over UDP.

The sequence: :meth:`MelfaLink.start` (command 0, the reply gives the current joints),
then :meth:`MelfaLink.move` every period (command 1, absolute joint targets), and
:meth:`MelfaLink.end` (command 255). A reply is awaited for ``timeout_periods`` periods;
a miss counts as a lost packet, and after ``max_lost`` in a row the link ends itself and
raises :class:`LinkLostError`. Replies are matched to requests by ``ccount`` (the
emulator echoes it; a real controller's own counter is logged as it comes); a stale one
is counted as late and skipped; one from any address but the controller's is ignored and
counted. Joints here are the controller's J1..J6 [rad]; the robot description's joint
map converts to and from the model's q.
"""

from __future__ import annotations

import contextlib
import socket
import time
from dataclasses import dataclass

from control.errors import TwincellError
from hardware.mxt import (
    CMD_END,
    CMD_MOVE,
    CMD_NONE,
    TYPE_FB_JOINT,
    TYPE_JOINT,
    MxtPacket,
    PacketError,
    joints_to_dat,
)

__all__ = ["LinkLostError", "LinkStats", "MelfaLink"]


class LinkLostError(TwincellError):
    """Too many packets lost in a row: the link ended itself."""


@dataclass
class LinkStats:
    """Counters of the link's health."""

    sent: int = 0
    received: int = 0
    lost: int = 0
    lost_in_row: int = 0
    late: int = 0
    foreign: int = 0
    garbage: int = 0


class MelfaLink:
    """A UDP link to the controller (or the emulator).

    Args:
        host, port: The controller's address (factory: 192.168.0.20, port 10000).
        period_s: The controller's period [s].
        timeout_periods: Periods to wait for a reply before counting it lost.
        max_lost: Lost packets in a row after which the link ends itself.
    """

    def __init__(
        self,
        host: str,
        port: int = 10000,
        period_s: float = 0.0071,
        timeout_periods: float = 2.0,
        max_lost: int = 100,
    ) -> None:
        self.peer = (socket.gethostbyname(host), int(port))
        self.period_s = period_s
        self.timeout_s = timeout_periods * period_s
        self.max_lost = max_lost
        self.stats = LinkStats()
        self._count = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("0.0.0.0" if self.peer[0] != "127.0.0.1" else "127.0.0.1", 0))
        self.local = self._sock.getsockname()
        self.last_feedback: tuple[float, ...] | None = None
        self.ended = False

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> MelfaLink:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.ended:
            with contextlib.suppress(OSError):
                self.end()
        self.close()

    def _exchange(self, packet: MxtPacket) -> MxtPacket | None:
        self._count = (self._count + 1) & 0xFFFFFFFF
        packet = MxtPacket(**{**packet.__dict__, "ccount": self._count})
        self._sock.sendto(packet.encode(), self.peer)
        self.stats.sent += 1
        deadline = time.monotonic() + self.timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self._sock.settimeout(left)
            try:
                data, addr = self._sock.recvfrom(2048)
            except TimeoutError:
                break
            if (addr[0], addr[1]) != self.peer:
                self.stats.foreign += 1
                continue
            try:
                reply = MxtPacket.decode(data)
            except PacketError:
                self.stats.garbage += 1
                continue
            if reply.ccount != self._count:
                self.stats.late += 1  # an answer to an earlier request
                continue
            self.stats.received += 1
            self.stats.lost_in_row = 0
            return reply
        self.stats.lost += 1
        self.stats.lost_in_row += 1
        if self.stats.lost_in_row >= self.max_lost:
            self.end(wait=False)
            raise LinkLostError(
                f"{self.stats.lost_in_row} packets lost in a row from {self.peer[0]}:"
                f"{self.peer[1]}; real-time control ended"
            )
        return None

    def start(self) -> tuple[float, ...]:
        """Open real-time control; returns the controller's joints J1..J6 [rad]."""
        for _ in range(max(3, self.max_lost)):
            reply = self._exchange(MxtPacket(command=CMD_NONE, recv_type=TYPE_FB_JOINT))
            if reply is not None:
                self.last_feedback = reply.joints()[:6]
                return self.last_feedback
        raise LinkLostError(f"no answer from the controller at {self.peer[0]}:{self.peer[1]}")

    def move(self, J_rad: tuple[float, ...] | list[float]) -> tuple[float, ...] | None:
        """Send one period's joint targets J1..J6 [rad]; returns the feedback joints, or
        None when the reply was lost."""
        packet = MxtPacket(
            command=CMD_MOVE,
            send_type=TYPE_JOINT,
            recv_type=TYPE_FB_JOINT,
            dat=joints_to_dat(list(J_rad)),
        )
        reply = self._exchange(packet)
        if reply is None:
            return None
        self.last_feedback = reply.joints()[:6]
        return self.last_feedback

    def end(self, wait: bool = True) -> None:
        """End real-time control (command 255)."""
        self.ended = True
        packet = MxtPacket(command=CMD_END, recv_type=TYPE_FB_JOINT)
        if wait:
            self.max_lost = 1 << 30  # the end is best effort: never raise here
            self._exchange(packet)
        else:
            self._count = (self._count + 1) & 0xFFFFFFFF
            self._sock.sendto(
                MxtPacket(**{**packet.__dict__, "ccount": self._count}).encode(), self.peer
            )
