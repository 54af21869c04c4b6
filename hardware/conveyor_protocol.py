"""The conveyor board's serial protocol (``hardware/conveyor_firmware/protocol.md``):
checksummed ASCII lines, ``BODY*CC\\n`` with CC the XOR of the body's bytes.

Positions travel in micrometres and speeds in micrometres per second (the firmware's
integers); :class:`BoardState` carries them in metres.
"""

from __future__ import annotations

from typing import NamedTuple

from control.errors import TwincellError

__all__ = [
    "FLAG_NAMES",
    "LINE_MAX",
    "PROTOCOL_VERSION",
    "STOP_FAULTS",
    "BoardState",
    "ProtocolError",
    "flag_names",
    "frame",
    "parse_line",
    "parse_state",
]

PROTOCOL_VERSION = 1
LINE_MAX = 40  # longest line body + checksum the board accepts, without the newline

FLAG_ENABLED = 1
FLAG_WATCHDOG = 2
FLAG_POSITION = 4
FLAG_SPEED = 8
FLAG_ENCODER = 16
FLAG_SATURATED = 32
STOP_FAULTS = FLAG_WATCHDOG | FLAG_POSITION | FLAG_SPEED
FLAG_NAMES = {
    FLAG_ENABLED: "enabled",
    FLAG_WATCHDOG: "watchdog",
    FLAG_POSITION: "position limit",
    FLAG_SPEED: "speed limit",
    FLAG_ENCODER: "encoder",
    FLAG_SATURATED: "saturated",
}


class ProtocolError(TwincellError):
    """A line from the board that does not parse: bad framing, checksum or fields."""

    def __init__(self, line: bytes, why: str):
        super().__init__(f"conveyor board sent {line!r}: {why}")
        self.line = line
        self.why = why


class BoardState(NamedTuple):
    """One state line of the board.

    Attributes:
        seq: Sequence number of the last reference the board accepted.
        t_ms: The board's uptime [ms] (it restarts at a reset).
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


def flag_names(flags: int) -> list[str]:
    """The names of the bits set in ``flags``."""
    return [name for bit, name in FLAG_NAMES.items() if flags & bit]


def checksum(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def frame(body: str) -> bytes:
    """The line for ``body`` (printable ASCII without ``*``), checksum and newline."""
    raw = body.encode("ascii")
    if b"*" in raw or len(raw) + 3 > LINE_MAX:
        raise ValueError(f"not a protocol body: {body!r}")
    return b"%s*%02X\n" % (raw, checksum(raw))


def parse_line(line: bytes) -> list[str]:
    """The fields of one received line (with or without its newline), the checksum
    checked; :class:`ProtocolError` when it is not a valid line."""
    text = line.rstrip(b"\r\n")
    star = text.rfind(b"*")
    if star < 1 or len(text) != star + 3:
        raise ProtocolError(line, "no body*checksum framing")
    body, hx = text[:star], text[star + 1 :]
    try:
        want = int(hx, 16)
    except ValueError:
        raise ProtocolError(line, "checksum is not hex") from None
    if checksum(body) != want:
        raise ProtocolError(line, f"checksum {checksum(body):02X}, line says {hx.decode()}")
    try:
        return body.decode("ascii").split(",")
    except UnicodeDecodeError:
        raise ProtocolError(line, "not ASCII") from None


def parse_state(fields: list[str], line: bytes = b"") -> BoardState:
    """A :class:`BoardState` from the fields of an ``S`` line."""
    if len(fields) != 7 or fields[0] != "S":
        raise ProtocolError(line, "expected S,seq,t_ms,pos_um,speed_um_s,pwm_permille,flags")
    try:
        seq, t_ms, pos, speed, pwm, flags = (int(f) for f in fields[1:])
    except ValueError:
        raise ProtocolError(line, "a state field is not an integer") from None
    return BoardState(seq, t_ms, pos / 1e6, speed / 1e6, pwm / 1e3, flags)
