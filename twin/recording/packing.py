"""Recorded periods packed into protobuf's wire format a batch at a time, with numpy:
``/tf``'s ``foxglove.FrameTransforms`` and the signals' ``twincell.*`` (:mod:`.schemas`).

They are nearly all the recording process does. Built one period at a time as Foxglove's
and protobuf's message objects, they and their logging cost it some 130 us a period of the
default job; here each message's bytes are a template made once for its layout (the
frames' names, which fields are set, the stamp's length), and a batch's numbers go into
copies of it in one numpy assignment per message kind and layout: 40 us a period in
batches of 40, 23 us in batches of 200, most of it the SDK's logging and compression
(``benchmarks/bench_recording.py`` measures what the recording costs a run).

The bytes are those protobuf's encoders write, field by field in their numbers' order,
but for a zero, which is written rather than left out (a decoder reads it as the default
it is): the tests decode them with protobuf and compare with the SDK's own encoding.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from twin.recording.frames import Slot

__all__ = [
    "SignalPacker",
    "TransformsPacker",
    "period_array",
    "placed",
    "groups",
    "slot_values",
    "stamp_groups",
    "varint",
]

_BYTES8 = np.arange(8)


def varint(n: int) -> bytes:
    """``n`` (>= 0) as a base-128 varint."""
    out = bytearray()
    while n > 0x7F:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _field(number: int, body: bytes) -> bytes:
    """A length-delimited field (a message, a string, packed numbers)."""
    return varint(number << 3 | 2) + varint(len(body)) + body


def stamp_groups(t_ns: Sequence[int]) -> list[tuple[list[int], np.ndarray]]:
    """The ``google.protobuf.Timestamp`` of each of ``t_ns`` (B,) [ns], as the field
    ``timestamp`` (1) of the message it stamps, a batch at once: the periods whose stamps
    are as long, and those stamps (n, length) as bytes, each."""
    t = np.asarray(t_ns, dtype=np.int64)  # (below 2^63 ns: 292 years)
    if len(t) and t.min() < 0:
        raise ValueError(f"a time before 0: {t.min()} ns")
    seconds, nanos = np.divmod(t, 1_000_000_000)
    (sec, n_sec), (ns, n_ns) = _varints(seconds), _varints(nanos)
    out = []
    for (a, b), idx in groups(list(zip(n_sec.tolist(), n_ns.tolist(), strict=True))):
        cols = []
        if a:
            cols += [np.full((len(idx), 1), 0x08, np.uint8), sec[idx, :a]]
        if b:
            cols += [np.full((len(idx), 1), 0x10, np.uint8), ns[idx, :b]]
        body = (a + 1 if a else 0) + (b + 1 if b else 0)
        head = np.tile(np.array([0x0A, body], dtype=np.uint8), (len(idx), 1))
        out.append((idx, np.concatenate([head, *cols], axis=1)))
    return out


def _varints(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values below 2^35 (the seconds of an int64 of nanoseconds; nanoseconds) as
    varints: their bytes (B, 5) and lengths (B,), 0 for a zero (a field left out)."""
    shifts = 7 * np.arange(5)
    groups7 = (v[:, None] >> shifts) & 0x7F
    length = np.where(v > 0, 1, 0) + ((v[:, None] >> shifts[1:]) > 0).sum(axis=1)
    more = np.arange(5) < (length[:, None] - 1)
    return (groups7 | np.where(more, 0x80, 0)).astype(np.uint8), length


def period_array(bodies: list[bytes], n_columns: int) -> np.ndarray:
    """Period frames' bodies (:func:`twin.recording.wire.period_frame`) as one record
    array: ``t_ns``, ``part`` (-1: none), ``q7_part`` [m], ``row`` (the CSV's row)."""
    dtype = np.dtype(
        [("t_ns", "<i8"), ("part", "<i4"), ("q7_part", "<f8"), ("row", "<f8", (n_columns,))]
    )
    return np.frombuffer(b"".join(bodies), dtype=dtype)


def slot_values(
    slots: Sequence[Slot], c, q: np.ndarray, q7: np.ndarray, travel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The slots' translations (B, n, 3) and quaternions (B, n, 4) for B periods' joint
    angles ``q`` (B, 6), q7 (B,) and the part's travel (B,): what
    :meth:`twin.recording.frames.Slot.at` gives one period."""
    origin = np.array([s.origin for s in slots], dtype=float)
    code = np.array([{None: 0, "q7": 1, "part": 2}[s.along] for s in slots])
    along = np.stack([np.zeros_like(q7), q7, travel], axis=1)[:, code]  # (B, n)
    P = origin + along[:, :, None] * np.asarray(c, dtype=float)
    Q = np.broadcast_to(np.array([s.quat for s in slots], dtype=float), (len(q7), len(slots), 4))
    turned = [k for k, s in enumerate(slots) if s.joint is not None]
    if turned:
        Q = Q.copy()
        half = q[:, [slots[k].joint for k in turned]] / 2  # (B, t)
        axes = np.array([slots[k].axis for k in turned], dtype=float)
        Q[:, turned, :3] = np.sin(half)[:, :, None] * axes
        Q[:, turned, 3] = np.cos(half)
    return P, Q


class _Layout:
    """A message's bytes with blanks, and where a batch's numbers and stamps go."""

    def __init__(self, pieces: list[tuple[str, bytes | int]]) -> None:
        # pieces: ("bytes", b"..."), ("double", k) (k-th number, 8 bytes), ("float", k),
        # ("stamp", length)
        template, numbers, stamps = bytearray(), [], []
        for kind, what in pieces:
            if kind == "bytes":
                template += what
            elif kind == "stamp":
                stamps.extend(range(len(template), len(template) + what))
                template += bytes(what)
            else:
                width = 8 if kind == "double" else 4
                numbers.append(len(template))
                template += bytes(width)
        self.template = np.frombuffer(bytes(template), dtype=np.uint8)
        self.size = len(template)
        self.width = 8 if any(k == "double" for k, _ in pieces) else 4
        self.numbers = (np.array(numbers, dtype=int)[:, None] + _BYTES8[: self.width]).ravel()
        self.stamps = np.array(stamps, dtype=int)

    def fill(self, values: np.ndarray, stamps: np.ndarray | None = None) -> list[bytes]:
        """B messages: ``values`` (B, numbers) as this layout's numbers (as doubles or
        floats), ``stamps`` (B, length) uint8 as its stamps, each."""
        n = len(values)
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = self.template
        kind = "<f8" if self.width == 8 else "<f4"
        with np.errstate(over="ignore"):  # (beyond a float's range: inf, as protobuf's)
            raw = np.ascontiguousarray(values, dtype=kind).view(np.uint8)
        out[:, self.numbers] = raw.reshape(n, -1)
        if stamps is not None and len(self.stamps):
            out[:, self.stamps] = np.tile(stamps, len(self.stamps) // stamps.shape[1])
        data, size = out.tobytes(), self.size
        return [data[i * size : (i + 1) * size] for i in range(n)]


def groups(keys: Sequence) -> list[tuple[object, list[int]]]:
    """The indices of each key among ``keys``, keys in the order they first come."""
    out: dict = {}
    for i, key in enumerate(keys):
        out.setdefault(key, []).append(i)
    return list(out.items())


def placed(n: int, parts: list[tuple[list[int], list[bytes]]]) -> list[bytes]:
    """n messages made a group at a time, (the group's indices, its messages) each, back
    in their order."""
    if len(parts) == 1:
        return parts[0][1]
    out: list = [b""] * n
    for idx, messages in parts:
        for i, message in zip(idx, messages, strict=True):
            out[i] = message
    return out


class TransformsPacker:
    """``foxglove.FrameTransforms`` of a batch of periods, each transform stamped with
    its period's time."""

    def __init__(self) -> None:
        self._layouts: dict[tuple, _Layout] = {}

    def pack(
        self, t_ns: Sequence[int], names: Sequence[tuple[str, str]], P: np.ndarray, Q: np.ndarray
    ) -> list[bytes]:
        """B messages of the frames ``names`` ((parent, child) each), their translations
        ``P`` (B, n, 3) and quaternions ``Q`` (B, n, 4), stamped ``t_ns`` (B,)."""
        values = np.concatenate([P, Q], axis=2).reshape(len(P), -1)
        names = tuple(names)
        parts = []
        for idx, raw in stamp_groups(t_ns):
            one = idx if len(idx) < len(P) else slice(None)
            messages = self._layout(names, raw.shape[1]).fill(values[one], raw)
            parts.append((idx, messages))
        return placed(len(P), parts)

    def _layout(self, names: tuple[tuple[str, str], ...], stamp_len: int) -> _Layout:
        key = (names, stamp_len)
        if key not in self._layouts:
            pieces: list = []
            k = 0
            for parent, child in names:
                ids = _field(2, parent.encode()) + _field(3, child.encode())
                length = stamp_len + len(ids) + 2 + 27 + 2 + 36
                pieces += [("bytes", b"\x0a" + varint(length)), ("stamp", stamp_len)]
                pieces.append(("bytes", ids + b"\x22\x1b"))  # translation: field 4, 27 bytes
                for tag in (0x09, 0x11, 0x19):
                    pieces += [("bytes", bytes([tag])), ("double", k)]
                    k += 1
                pieces.append(("bytes", b"\x2a\x24"))  # rotation: field 5, 36 bytes
                for tag in (0x09, 0x11, 0x19, 0x21):
                    pieces += [("bytes", bytes([tag])), ("double", k)]
                    k += 1
            self._layouts[key] = _Layout(pieces)
        return self._layouts[key]


class SignalPacker:
    """One of :data:`.schemas.SIGNALS` for a batch of periods' CSV rows (``columns``:
    the rows' column names in order): its fields numbered as the schema numbers them, a
    NaN (the CSV's empty cell) left out, a group whole or not at all (a NaN in it)."""

    def __init__(self, signal, columns: Sequence[str]) -> None:
        col = {c: i for i, c in enumerate(columns)}
        self.double = signal.double
        self._fields = [col[name] for name in signal.fields]
        self._groups = [[col[c] for c in cols] for _, cols in signal.groups]
        self._wire = 1 if signal.double else 5
        self._layouts: dict[bytes, _Layout] = {}

    def pack(self, rows: np.ndarray) -> list[bytes]:
        """B messages of ``rows`` (B, columns)."""
        fields = rows[:, self._fields]
        present = ~np.isnan(fields)
        whole = [~np.isnan(rows[:, idx]).any(axis=1) for idx in self._groups]
        mask = np.concatenate([present, np.stack(whole, axis=1)], axis=1) if whole else present
        keys = [m.tobytes() for m in np.packbits(mask, axis=1)]
        parts = []
        for key, idx in groups(keys):
            sel = mask[idx[0]]
            one = idx if len(idx) < len(rows) else slice(None)
            values = [fields[one][:, sel[: len(self._fields)]]]
            for g, cols in enumerate(self._groups):
                if sel[len(self._fields) + g]:
                    values.append(rows[one][:, cols])
            messages = self._layout(key, sel).fill(np.concatenate(values, axis=1))
            parts.append((idx, messages))
        return placed(len(rows), parts)

    def _layout(self, key: bytes, sel: np.ndarray) -> _Layout:
        if key not in self._layouts:
            kind = "double" if self.double else "float"
            width = 8 if self.double else 4
            pieces: list = []
            k = 0
            for n in range(len(self._fields)):
                if sel[n]:
                    pieces += [("bytes", varint((n + 1) << 3 | self._wire)), (kind, k)]
                    k += 1
            first = len(self._fields) + 1
            for g, idx in enumerate(self._groups):
                if sel[len(self._fields) + g]:
                    head = varint((first + g) << 3 | 2) + varint(width * len(idx))
                    pieces.append(("bytes", head))
                    for _ in idx:
                        pieces.append((kind, k))
                        k += 1
            self._layouts[key] = _Layout(pieces)
        return self._layouts[key]
