"""The CR750-D controller's real-time external control packet ("MXT", SPEC section 8).

196 bytes, little-endian, no padding, the same layout both ways:

====== ============================ ==========================================
offset field                        type
====== ============================ ==========================================
0      command                      u16 (0 none, 1 move, 255 end)
2      send_type, 4 recv_type       u16 (0 none, 1 pose, 2 joint, 3 pulse, ...)
6      reserve                      u16
8      dat                          40 bytes (joint: 8 x f32 [rad], then 8 bytes)
48     send_io_type, recv_io_type   u16
52     bit_top, bit_mask, io_data   u16
58     tcount                       u16 (cycles without communication)
60     ccount                       u32 (packet counter)
64     monitor slots 1..3           (u16 type, u16 reserve, 40 bytes dat) x 3
====== ============================ ==========================================
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from control.errors import TwincellError

__all__ = [
    "CMD_END",
    "CMD_MOVE",
    "CMD_NONE",
    "PACKET_SIZE",
    "MxtPacket",
    "PacketError",
    "TYPE_FB_JOINT",
    "TYPE_JOINT",
    "TYPE_NONE",
    "joints_from_dat",
    "joints_to_dat",
]

CMD_NONE, CMD_MOVE, CMD_END = 0, 1, 255
TYPE_NONE, TYPE_POSE, TYPE_JOINT, TYPE_PULSE = 0, 1, 2, 3
TYPE_FB_POSE, TYPE_FB_JOINT, TYPE_FB_PULSE = 7, 8, 9
_KNOWN_TYPES = frozenset(range(12))

_HEAD = struct.Struct("<HHHH40sHHHHHHI")  # 64 bytes
_SLOT = struct.Struct("<HH40s")  # 44 bytes
PACKET_SIZE = _HEAD.size + 3 * _SLOT.size
assert PACKET_SIZE == 196
_JOINTS = struct.Struct("<8f")  # 32 of dat's 40 bytes


class PacketError(TwincellError):
    """Bytes that are not an MXT packet (wrong size, unknown command or type)."""


def joints_to_dat(J: tuple[float, ...] | list[float]) -> bytes:
    """Up to eight joint values [rad] as the 40 bytes of a joint ``dat`` field."""
    values = list(J)[:8] + [0.0] * (8 - min(len(J), 8))
    return _JOINTS.pack(*values) + bytes(8)


def joints_from_dat(dat: bytes) -> tuple[float, ...]:
    """The eight f32 joint values [rad] of a joint ``dat`` field."""
    return _JOINTS.unpack_from(dat)


@dataclass(frozen=True)
class MxtPacket:
    """One packet, either way. Field names follow Mitsubishi's structure (SPEC section 8)."""

    command: int = CMD_NONE
    send_type: int = TYPE_NONE
    recv_type: int = TYPE_NONE
    reserve: int = 0
    dat: bytes = bytes(40)
    send_io_type: int = 0
    recv_io_type: int = 0
    bit_top: int = 0
    bit_mask: int = 0
    io_data: int = 0
    tcount: int = 0
    ccount: int = 0
    slots: tuple[tuple[int, int, bytes], ...] = field(
        default_factory=lambda: ((0, 0, bytes(40)),) * 3
    )

    def encode(self) -> bytes:
        head = _HEAD.pack(
            self.command,
            self.send_type,
            self.recv_type,
            self.reserve,
            self.dat,
            self.send_io_type,
            self.recv_io_type,
            self.bit_top,
            self.bit_mask,
            self.io_data,
            self.tcount,
            self.ccount,
        )
        return head + b"".join(_SLOT.pack(t, r, d) for t, r, d in self.slots)

    @classmethod
    def decode(cls, data: bytes) -> MxtPacket:
        """Parse 196 bytes; :class:`PacketError` for anything else (never another error)."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise PacketError(f"expected bytes, got {type(data).__name__}")
        if len(data) != PACKET_SIZE:
            raise PacketError(f"expected {PACKET_SIZE} bytes, got {len(data)}")
        data = bytes(data)
        (cmd, st, rt, res, dat, sio, rio, top, mask, io, tc, cc) = _HEAD.unpack_from(data, 0)
        if cmd not in (CMD_NONE, CMD_MOVE, CMD_END):
            raise PacketError(f"unknown command {cmd}")
        if st not in _KNOWN_TYPES or rt not in _KNOWN_TYPES:
            raise PacketError(f"unknown data type (send {st}, recv {rt})")
        slots = tuple(_SLOT.unpack_from(data, _HEAD.size + k * _SLOT.size) for k in range(3))
        return cls(cmd, st, rt, res, dat, sio, rio, top, mask, io, tc, cc, slots)

    def joints(self) -> tuple[float, ...]:
        """The joints carried in ``dat`` [rad] (meaningful for the joint types)."""
        return joints_from_dat(self.dat)
