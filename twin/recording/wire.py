"""What goes down the pipe from the case loop to the recording process: frames of a kind
byte and a length, a period's as packed numbers (its time, the part in the cell, the
CSV's row as doubles: no pickling in the loop), the rest (events, pictures, the path)
pickled."""

from __future__ import annotations

import array
import pickle
import struct
from collections.abc import Iterator

__all__ = ["FrameReader", "item_frame", "period_frame"]

_HEAD = struct.Struct("<cI")  # kind, the body's length [bytes]
_PERIOD = struct.Struct("<qid")  # time [ns], the part in the cell (-1: none), its q7 [m]


def period_frame(t_ns: int, row: list[float], part: tuple[int, float] | None) -> bytes:
    """A recorded period: its time [ns], its CSV row, the scene's part in the cell
    (index, q7 when it arrived [m]) or None."""
    index, q7 = part if part is not None else (-1, 0.0)
    body = _PERIOD.pack(t_ns, index, q7) + array.array("d", row).tobytes()
    return _HEAD.pack(b"p", len(body)) + body


def item_frame(kind: bytes, *fields: object) -> bytes:
    """Any other item (``kind``: one byte), its fields pickled."""
    body = pickle.dumps(fields, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEAD.pack(kind, len(body)) + body


class FrameReader:
    """Frames from the bytes as they come: :meth:`feed` them, and take each whole frame
    as (kind, fields); a period's fields are its body alone, as it came (a batch of
    them is read at once: :func:`twin.recording.packing.period_array`)."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> Iterator[tuple[bytes, tuple]]:
        self._buf += data
        buf, at = self._buf, 0
        while len(buf) - at >= _HEAD.size:
            kind, n = _HEAD.unpack_from(buf, at)
            start = at + _HEAD.size
            if len(buf) - start < n:
                break
            body = bytes(buf[start : start + n])
            at = start + n
            if kind == b"p":
                yield kind, (body,)
            else:
                yield kind, pickle.loads(body)
        del buf[:at]
