"""The PC side of the CR750-D's real-time external control (SPEC section 8): one MXT
packet each way per controller period, over UDP.

The sequence: :meth:`MelfaLink.start` (command 0, the reply gives the current joints),
then :meth:`MelfaLink.move` every period (command 1, absolute joint targets), and
:meth:`MelfaLink.end` (command 255).

One request, one reply, as the controller answers (Mitsubishi's Ethernet manual; SPEC
section 8): before a request, whatever replies are still queued are drained and counted
late; then any well-formed 196-byte reply from the controller's address within
``timeout_periods`` periods is this period's feedback (the newest, if several came). No
counter is matched: the reply's CCount is the controller's own count of communications
(it starts wherever the controller's Mxt started) and its TCount the communications the
controller could not make; both are kept (:attr:`MelfaLink.last_reply`), and TCount's
rises are counted as the controller's misses (:attr:`LinkStats.controller_misses`). A
period without a reply counts as a lost packet; after ``max_lost`` in a row the link ends
itself and raises :class:`LinkLostError`. A reply from any other address is ignored and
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

__all__ = ["LinkLostError", "LinkStats", "MelfaLink", "ReplyCounters"]


class LinkLostError(TwincellError):
    """Too many packets lost in a row: the link ended itself."""


@dataclass
class LinkStats:
    """Counters of the link's health.

    Attributes:
        sent, received: Requests sent, periods that got their reply (in their wait, or
            late).
        lost: Periods whose reply never came (none by the next request); lost_in_row,
            the present run of them.
        late: Replies that came after their period's wait (drained before the next
            request: that period counts late, not lost), and replies superseded by a
            newer one in the same wait.
        replies: Well-formed replies read, in time or not.
        foreign: Datagrams from another address. garbage: malformed datagrams.
        controller_misses: Communications the controller reports it could not make (the
            rises of the replies' TCount).
    """

    sent: int = 0
    received: int = 0
    lost: int = 0
    lost_in_row: int = 0
    late: int = 0
    replies: int = 0
    foreign: int = 0
    garbage: int = 0
    controller_misses: int = 0


@dataclass(frozen=True)
class ReplyCounters:
    """The counters of the controller's last reply: CCount, its count of
    communications; TCount, the communications it could not make."""

    ccount: int
    tcount: int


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
        self.last_reply: ReplyCounters | None = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("0.0.0.0" if self.peer[0] != "127.0.0.1" else "127.0.0.1", 0))
        self.local = self._sock.getsockname()
        self.last_feedback: tuple[float, ...] | None = None
        self.last_foreign: tuple[str, int] | None = None  # the last other sender's address
        self.last_sent_s: float | None = None  # when the last request went out [monotonic]
        self.ended = False
        self._waiting_late = False  # the last period's wait ended without its reply

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> MelfaLink:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.ended:
            with contextlib.suppress(OSError):
                self.end()
        self.close()

    def _receive(self, timeout_s: float) -> MxtPacket | None:
        """The next well-formed reply from the controller within ``timeout_s`` (0: only
        what is queued already), or None; other datagrams are counted and skipped."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            self._sock.settimeout(max(left, 0.0) if left > 0 else 0.0)
            try:
                data, addr = self._sock.recvfrom(2048)
            except (TimeoutError, BlockingIOError):
                return None
            if (addr[0], addr[1]) != self.peer:
                self.stats.foreign += 1
                self.last_foreign = (addr[0], addr[1])
                continue
            try:
                reply = MxtPacket.decode(data)
            except PacketError:
                self.stats.garbage += 1
                continue
            self.stats.replies += 1
            return reply

    def _drain(self) -> MxtPacket | None:
        """Every reply already queued; the newest (None if none)."""
        newest = None
        while (reply := self._receive(0.0)) is not None:
            newest = reply
        return newest

    def _exchange(self, packet: MxtPacket, timeout_s: float | None = None) -> MxtPacket | None:
        if self._drain() is not None:
            self.stats.late += 1  # (and any before it: one count per period)
            if self._waiting_late:  # the last period's reply came after all
                self.stats.lost -= 1
                self.stats.received += 1
                self.stats.lost_in_row = 0
        self._waiting_late = False
        self._sock.sendto(packet.encode(), self.peer)
        self.last_sent_s = time.monotonic()
        self.stats.sent += 1
        wait = self.timeout_s if timeout_s is None else min(timeout_s, self.timeout_s)
        reply = self._receive(wait)
        if reply is not None:
            newer = self._drain()
            if newer is not None:  # several in the wait: the newest is this period's
                self.stats.late += 1
                reply = newer
            self._note_counters(reply)
            self.stats.received += 1
            self.stats.lost_in_row = 0
            return reply
        self.stats.lost += 1
        self.stats.lost_in_row += 1
        self._waiting_late = True
        if self.stats.lost_in_row >= self.max_lost:
            self.end(wait=False)
            raise LinkLostError(
                f"{self.stats.lost_in_row} packets lost in a row from {self.peer[0]}:"
                f"{self.peer[1]}; real-time control ended"
            )
        return None

    def _note_counters(self, reply: MxtPacket) -> None:
        """Keep the reply's counters; count the rises of TCount (it wraps at 2^16)."""
        prev = self.last_reply
        if prev is not None:
            self.stats.controller_misses += (reply.tcount - prev.tcount) & 0xFFFF
        self.last_reply = ReplyCounters(reply.ccount, reply.tcount)

    def start(self) -> tuple[float, ...]:
        """Open real-time control; returns the controller's joints J1..J6 [rad]."""
        for _ in range(max(3, self.max_lost)):
            reply = self._exchange(MxtPacket(command=CMD_NONE, recv_type=TYPE_FB_JOINT))
            if reply is not None:
                self.last_feedback = reply.joints()[:6]
                return self.last_feedback
        raise LinkLostError(f"no answer from the controller at {self.peer[0]}:{self.peer[1]}")

    def poll(self) -> tuple[float, ...] | None:
        """One command 0 (none: it asks for the feedback joints and commands nothing):
        the controller's joints J1..J6 [rad], or None when the reply was lost. However
        many are lost, it never ends the link (no end packet goes out)."""
        lost_max, self.max_lost = self.max_lost, 1 << 30
        try:
            reply = self._exchange(MxtPacket(command=CMD_NONE, recv_type=TYPE_FB_JOINT))
        finally:
            self.max_lost = lost_max
        if reply is None:
            return None
        self.last_feedback = reply.joints()[:6]
        return self.last_feedback

    def move(
        self, J_rad: tuple[float, ...] | list[float], timeout_s: float | None = None
    ) -> tuple[float, ...] | None:
        """Send one period's joint targets J1..J6 [rad]; returns the feedback joints, or
        None when the reply was lost. ``timeout_s`` shortens the wait below its two
        periods (a loop that must not miss its next tick)."""
        packet = MxtPacket(
            command=CMD_MOVE,
            send_type=TYPE_JOINT,
            recv_type=TYPE_FB_JOINT,
            dat=joints_to_dat(list(J_rad)),
        )
        reply = self._exchange(packet, timeout_s)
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
            self._sock.sendto(packet.encode(), self.peer)
