"""The conveyor board's serial protocol (``hardware/conveyor_firmware/protocol.md``):
checked ASCII lines, ``BODY*CC\\n`` with CC the CRC-8 of the body's bytes (polynomial 0x07,
from 0, not reflected: avr-libc's ``_crc8_ccitt_update``, which the firmware uses).

Positions travel in micrometres and speeds in micrometres per second (the firmware's
integers); :class:`BoardState` carries them in metres.
"""

from __future__ import annotations

from typing import NamedTuple

from control.errors import TwincellError

__all__ = [
    "FLAG_NAMES",
    "LINE_MAX",
    "OUT_MAX",
    "PROTOCOL_VERSION",
    "STOP_FAULTS",
    "BoardState",
    "BootLine",
    "Diagnostics",
    "ProtocolError",
    "crc8",
    "flag_names",
    "frame",
    "parse_boot",
    "parse_diagnostics",
    "parse_line",
    "parse_state",
]

PROTOCOL_VERSION = 2
LINE_MAX = 40  # longest line body + CRC the board accepts, without the newline
OUT_MAX = 63  # longest line the board sends, without the newline

FLAG_ENABLED = 1
FLAG_WATCHDOG = 2
FLAG_POSITION = 4
FLAG_SPEED = 8
FLAG_ENCODER = 16
FLAG_SATURATED = 32
FLAG_FOLLOWING = 64
FLAG_STALL = 128
FLAG_HOMING = 256
FLAG_HOMED = 512
FLAG_HOME_FAULT = 1024
FLAG_REVERSAL_WAIT = 2048  # a reversal asked too soon after the last: the belt held at rest
FLAG_ACCEL_LIMIT = 4096  # the reference's change of speed cut to the belt's limit
STOP_FAULTS = (
    FLAG_WATCHDOG
    | FLAG_POSITION
    | FLAG_SPEED
    | FLAG_ENCODER
    | FLAG_FOLLOWING
    | FLAG_STALL
    | FLAG_HOME_FAULT
)
FLAG_NAMES = {
    FLAG_ENABLED: "enabled",
    FLAG_WATCHDOG: "watchdog",
    FLAG_POSITION: "position limit",
    FLAG_SPEED: "speed limit",
    FLAG_ENCODER: "encoder errors",
    FLAG_SATURATED: "saturated",
    FLAG_FOLLOWING: "following error",
    FLAG_STALL: "stall",
    FLAG_HOMING: "homing",
    FLAG_HOMED: "homed",
    FLAG_HOME_FAULT: "home switch",
    FLAG_REVERSAL_WAIT: "reversal wait",
    FLAG_ACCEL_LIMIT: "acceleration limit",
}


class ProtocolError(TwincellError):
    """A line from the board that does not parse: bad framing, CRC or fields."""

    def __init__(self, line: bytes, why: str):
        super().__init__(f"conveyor board sent {line!r}: {why}")
        self.line = line
        self.why = why


class BoardState(NamedTuple):
    """One state line of the board.

    Attributes:
        seq: Sequence number of the last reference the board accepted.
        t_ms: The board's uptime [ms] (it restarts at a reset and wraps at 2**32).
        pos_m: Measured position in the board's frame (zero where it booted) [m].
        speed_m_s: Measured speed [m/s].
        pwm: Duty cycle signed by the direction, in [-1, 1].
        flags: The flag bits (``FLAG_*``).
    """

    seq: int
    t_ms: int
    pos_m: float
    speed_m_s: float
    pwm: float
    flags: int

    @property
    def enabled(self) -> bool:
        return bool(self.flags & FLAG_ENABLED)

    @property
    def faults(self) -> int:
        return self.flags & STOP_FAULTS

    @property
    def homed(self) -> bool:
        return bool(self.flags & FLAG_HOMED)


def flag_names(flags: int) -> list[str]:
    """The names of the bits set in ``flags``."""
    return [name for bit, name in FLAG_NAMES.items() if flags & bit]


def _crc8_table() -> list[int]:
    table = []
    for b in range(256):
        c = b
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return table


_CRC8 = _crc8_table()


def crc8(body: bytes) -> int:
    """CRC-8 of ``body``: polynomial x^8 + x^2 + x + 1, from 0 (b"123456789" gives 0xF4)."""
    c = 0
    for b in body:
        c = _CRC8[c ^ b]
    return c


def _printable(raw: bytes) -> bool:
    return all(0x20 <= b <= 0x7E for b in raw)


def frame(body: str) -> bytes:
    """The line for ``body`` (printable ASCII without ``*``), CRC and newline."""
    raw = body.encode("ascii")
    if b"*" in raw or not _printable(raw) or len(raw) + 3 > LINE_MAX:
        raise ValueError(f"not a protocol body: {body!r}")
    return b"%s*%02X\n" % (raw, crc8(raw))


def parse_line(line: bytes) -> list[str]:
    """The fields of one received line (with or without its newline), its CRC checked;
    :class:`ProtocolError` when it is not a valid line."""
    text = line.rstrip(b"\r\n")
    if not _printable(text):
        raise ProtocolError(line, "a byte outside printable ASCII")
    star = text.rfind(b"*")
    if star < 1 or len(text) != star + 3:
        raise ProtocolError(line, "no body*CRC framing")
    body, hx = text[:star], text[star + 1 :]
    if any(c not in b"0123456789ABCDEF" for c in hx):
        raise ProtocolError(line, "CRC is not two upper-case hex digits")
    want = int(hx, 16)
    if crc8(body) != want:
        raise ProtocolError(line, f"CRC {crc8(body):02X}, line says {hx.decode()}")
    return body.decode("ascii").split(",")


def parse_state(fields: list[str], line: bytes = b"") -> BoardState:
    """A :class:`BoardState` from the fields of an ``S`` line."""
    if len(fields) != 7 or fields[0] != "S":
        raise ProtocolError(line, "expected S,seq,t_ms,pos_um,speed_um_s,pwm_permille,flags")
    try:
        seq, t_ms, pos, speed, pwm, flags = (int(f) for f in fields[1:])
    except ValueError:
        raise ProtocolError(line, "a state field is not an integer") from None
    return BoardState(seq, t_ms, pos / 1e6, speed / 1e6, pwm / 1e3, flags)


class BootLine(NamedTuple):
    """The board's boot line (``B``) or version reply (``V``).

    Attributes:
        tag: ``B`` or ``V``.
        name, version: The firmware's name and version.
        protocol: The protocol version it speaks.
        drum_radius_um: The drum radius the image was built for [um] (0: not said).
        counts_per_rev: The encoder counts per drum turn it was built for (0: not said).
        reset_cause: MCUSR at the last reset (bit 0 power-on, 1 external, 2 brown-out, 3
            the MCU's watchdog; 0 when a bootloader cleared it).
    """

    tag: str
    name: str
    version: str
    protocol: int
    drum_radius_um: int = 0
    counts_per_rev: int = 0
    reset_cause: int = 0

    @property
    def by_watchdog(self) -> bool:
        return bool(self.reset_cause & 0x08)


def parse_boot(fields: list[str], line: bytes = b"") -> BootLine:
    """A :class:`BootLine` from the fields of a ``B`` or ``V`` line. An older firmware's
    (four fields) parses too, so that the host can name the protocol it speaks."""
    if fields[0] not in ("B", "V") or len(fields) not in (4, 7):
        raise ProtocolError(line, "expected B|V,name,version,protocol,radius_um,counts,cause")
    try:
        numbers = [int(f) for f in fields[3:]]
    except ValueError:
        raise ProtocolError(line, "a version field is not an integer") from None
    return BootLine(fields[0], fields[1], fields[2], *numbers)


class Diagnostics(NamedTuple):
    """The board's counters (``D``): since its reset, the encoder's since ``C``."""

    encoder_errors: int
    replies_dropped: int  # replies that found the send buffer full
    lines_refused: int  # E replies it made (sent or dropped)


def parse_diagnostics(fields: list[str], line: bytes = b"") -> Diagnostics:
    """A :class:`Diagnostics` from the fields of a ``D`` line."""
    if len(fields) != 4 or fields[0] != "D":
        raise ProtocolError(line, "expected D,encoder_errors,replies_dropped,lines_refused")
    try:
        return Diagnostics(*(int(f) for f in fields[1:]))
    except ValueError:
        raise ProtocolError(line, "a diagnostics field is not an integer") from None
