"""The conveyor board's replies as :class:`hardware.conveyor.ConveyorLink` reads them:
lines off the port, each parsed (a state, an acknowledgement, a boot line), the board's
millisecond counter unwrapped, a reset seen, and a request answered."""

from __future__ import annotations

import time

from hardware.conveyor_errors import (
    ConveyorError,
    ConveyorFaultError,
    ConveyorLostError,
    ConveyorResetError,
)
from hardware.conveyor_protocol import (
    BoardState,
    ProtocolError,
    parse_line,
    parse_state,
)


class _BoardReplies:
    """ConveyorLink's part: see its module."""

    def _lines(self):
        """Complete lines received so far, parsed; bad ones counted and skipped."""
        import serial

        try:
            data = self._serial.read(4096)
        except (serial.SerialException, OSError) as e:
            raise ConveyorLostError(f"the conveyor's port failed: {e}") from e
        self._buf += data
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            self.stats.longest = max(self.stats.longest, len(line))
            try:
                fields = parse_line(line)
            except ProtocolError as e:
                self.stats.garbage += 1
                self.log.append(str(e))
                continue
            yield line, fields
        if len(self._buf) > 256:  # no newline in a long stretch: noise
            self.stats.garbage += 1
            self._buf = b""

    def _handle(self, line: bytes, fields: list[str]) -> None:
        kind = fields[0]
        if kind == "S":
            try:
                st = self._board_state(fields, line)
            except ProtocolError as e:
                self.stats.garbage += 1
                self.log.append(str(e))
                return
            if self._running and not st.enabled and not st.faults:
                self._halt()
                raise ConveyorFaultError(
                    "the conveyor board's motor is off with no fault named (was it sent E0?)",
                    st.flags,
                )
            if self._running:
                lag = (self._seq - st.seq) % 65536
                if lag > self._max_seq_lag:
                    self._halt()
                    raise ConveyorFaultError(
                        f"the conveyor board's state names reference {st.seq}, the last sent "
                        f"is {self._seq}: it is not taking this link's references"
                    )
            self.state = st
            self.stats.states += 1
            self._last_state_t = time.monotonic()
        elif kind == "B" and self._running:
            raise self._reset("its boot line arrived")
        elif kind == "E":
            self.stats.refused += 1
            self.log.append(f"the board refused a line: {','.join(fields)}")
            if self._running and fields[1:] == ["RNG"]:
                self._halt()
                raise ConveyorFaultError(
                    "the conveyor board refused a reference outside its limits (E,RNG)"
                )

    def _board_state(self, fields: list[str], line: bytes = b"") -> BoardState:
        """A state line's fields, its uptime unwrapped."""
        st = parse_state(fields, line)
        return st._replace(t_ms=self._unwrap(st.t_ms))

    def _unwrap(self, raw_ms: int) -> int:
        """The board's uptime past its 32-bit wrap (49.7 days); a step back that is not
        the wrap is a reset."""
        last = self._last_raw_t_ms
        if last is not None and raw_ms < last:
            if last - raw_ms > 2**31:
                self._wraps += 1
            else:
                raise self._reset(f"its uptime went back from {last} to {raw_ms} ms")
        self._last_raw_t_ms = raw_ms
        return raw_ms + self._wraps * 2**32

    def _reset(self, why: str) -> ConveyorResetError:
        self._running = False
        self.state = None
        self._last_raw_t_ms = None
        self._wraps = 0
        self.log.append(f"the conveyor board reset: {why}")
        return ConveyorResetError(
            f"the conveyor board reset during the run ({why}); its motor is stopped and its "
            "position lost: home the belt and start again"
        )

    def _read_available(self) -> None:
        for line, fields in self._lines():
            self._handle(line, fields)

    def _wait_line(self, accept, deadline: float) -> list[str] | None:
        while time.monotonic() < deadline:
            for line, fields in self._lines():
                if accept(fields):
                    return fields
                self._handle(line, fields)
            time.sleep(0.002)
        return None

    def _expect_ok(self, body: str) -> None:
        """Sends a command and requires its ``K`` (one naming this command)."""
        name = body.split(",")[0]
        reply = self._request(body, lambda f: f[0] == "E" or f[:2] == ["K", name])
        if reply is None or reply[0] != "K":
            why = "no answer" if reply is None else ",".join(reply)
            raise ConveyorError(f"the conveyor board refused {body!r}: {why}")

    def _request(self, body: str, accept, tries: int = 3) -> list[str] | None:
        """Sends ``body`` and waits for the reply ``accept`` takes, a few times."""
        for _ in range(tries):
            self._write(body)
            fields = self._wait_line(accept, time.monotonic() + 0.25)
            if fields is not None:
                return fields
        return None

    def _state_now(self) -> BoardState:
        """The board's state as it is now: what it sent before (replies to earlier
        references, queued) is read first, so the reply taken is this request's."""
        self._read_available()
        fields = self._request("S", lambda f: f[0] == "S")
        if fields is None:
            raise ConveyorLostError(f"the conveyor board on {self.port} does not report its state")
        st = self._board_state(fields)
        self.state = st
        return st
