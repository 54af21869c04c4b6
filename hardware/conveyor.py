"""The PC side of the conveyor board (an Arduino Nano closing the belt's PI loop, SPEC
section 9), over a serial port with pyserial.

:meth:`ConveyorLink.start` opens the port, waits for the board's boot line (opening the
port resets a Nano through DTR), checks the protocol's version and the drum and encoder
the firmware was built for, refuses a board that reports a latched fault (unless told to
clear it) and sets the position limits. Where the axis has a home switch,
:meth:`ConveyorLink.home` first runs the board's homing (its position 0 at the switch)
and :meth:`ConveyorLink.start` then moves the belt to the start; without one the belt's
position at the start is taken as the q7 it is told. :meth:`ConveyorLink.enable` switches the motor
on, just before the first period (the board's watchdog stops it 200 ms after the last
command). Then :meth:`ConveyorLink.command` every period: it reads the state lines that
arrived (without waiting) and sends the next reference, so a reply is at most a period
old and the serial line's time overlaps the period's computing. Each reply is checked:
the motor still enabled, the reference it names one we sent lately, no reference
refused. The board's frame starts where it booted (an incremental encoder); the link
adds the offset that puts the belt at the q7 it was told at start.

A board that resets mid-run (a boot line), falls silent, or disappears (the port fails)
raises :class:`ConveyorResetError` or :class:`ConveyorLostError`; a fault the board
reports (watchdog, limits, following error, stall, encoder) or a reply that does not
answer what was sent :class:`ConveyorFaultError`. The board stops its own motor in each
case; the link also sends a disable where it still can.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

from hardware.conveyor_errors import (
    ConveyorError,
    ConveyorFaultError,
    ConveyorLostError,
    ConveyorResetError,
)
from hardware.conveyor_protocol import (
    PROTOCOL_VERSION,
    BoardState,
    BootLine,
    Diagnostics,
    ProtocolError,
    flag_names,
    frame,
    parse_boot,
    parse_diagnostics,
)
from hardware.conveyor_replies import _BoardReplies

__all__ = [
    "ConveyorError",
    "ConveyorFaultError",
    "ConveyorLink",
    "ConveyorLostError",
    "ConveyorResetError",
    "ConveyorStats",
]

# The board's speed is its encoder's steps over 10 ms (52 um each: 5.2 mm/s a step);
# below this it saw no step in its window: the belt stands.
_STANDING_M_S = 2.5e-3


@dataclass
class ConveyorStats:
    """Counters of the link's health."""

    sent: int = 0
    states: int = 0
    refused: int = 0  # E lines from the board
    garbage: int = 0  # lines that did not parse
    longest: int = 0  # the longest line received, without its newline [bytes]


class ConveyorLink(_BoardReplies):
    """A serial link to the conveyor board (real, or the emulated one's pty).

    Args:
        port: The serial device (``/dev/ttyUSB0``, a pty's path).
        baud: Its speed (the firmware's: 115200).
        period_s: The period at which :meth:`command` will be called [s].
        ready_timeout_s: How long to wait for the boot line after opening [s] (a Nano's
            bootloader takes about 1.5 s).
        lost_after_s: No valid state for this long while running: the board is lost [s].
        drum: The drum radius [m] and encoder counts per turn of the belt this cell has:
            a firmware built for others is refused (None: not checked).
        clear_faults: Clear a fault the board has latched (from an earlier run) at start,
            instead of refusing to start; for an operator who has looked at the belt.
        reversal_min_s: The motor's least time between two reversals, as its firmware
            enforces it (the drive file's) [s]: after the belt is moved to the start, the
            run waits this long, so that its first move, either way, is not held by the
            board (the twin's belt starts with no reversal behind it).
    """

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        period_s: float = 0.0071,
        ready_timeout_s: float = 4.0,
        lost_after_s: float = 0.15,
        drum: tuple[float, int] | None = None,
        clear_faults: bool = False,
        reversal_min_s: float = 0.0,
    ) -> None:
        self.port = port
        self.baud = baud
        self.period_s = period_s
        self.ready_timeout_s = ready_timeout_s
        self.lost_after_s = lost_after_s
        self.drum = drum
        self.clear_faults = clear_faults
        self.reversal_min_s = reversal_min_s
        self.stats = ConveyorStats()
        self.version: str | None = None
        self.boot: BootLine | None = None
        self.home_q7_m: float | None = None  # the q7 of the home switch, once homed
        self.offset_m = 0.0
        self.state: BoardState | None = None  # its t_ms unwrapped past 2**32
        self.log: list[str] = []  # what went wrong, one line each, for the run's record
        self._serial = None
        self._buf = b""
        self._seq = 0
        self._last_state_t = 0.0
        self._last_raw_t_ms: int | None = None
        self._wraps = 0
        self._running = False
        self.silent = False  # see silence()
        # a reply may name a reference this many periods old (the line's and the board's
        # lag, and replies lost on the way); past that it is not taking ours
        self._max_seq_lag = round(lost_after_s / period_s) + 2

    # --- set-up ------------------------------------------------------------------

    def open(self) -> str:
        """Opens the port and waits for the board; returns its version string."""
        import serial

        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=0, write_timeout=0.5)
        except (serial.SerialException, OSError) as e:
            raise ConveyorLostError(f"cannot open the conveyor's port {self.port}: {e}") from e
        deadline = time.monotonic() + self.ready_timeout_s
        fields = self._wait_line(lambda f: f[0] == "B", deadline)
        if fields is None:
            # A board that did not reset on opening (no DTR) is asked directly.
            fields = self._request("V", lambda f: f[0] == "V")
        if fields is None:
            raise ConveyorLostError(
                f"no conveyor board answers on {self.port} within {self.ready_timeout_s:.1f} s "
                "(wrong port or baud rate, or no twincell firmware on it)"
            )
        try:
            boot = parse_boot(fields)
        except ProtocolError:
            boot = None
        if boot is None or boot.protocol != PROTOCOL_VERSION:
            raise ConveyorError(
                f"the board on {self.port} speaks {','.join(fields)}; this driver speaks "
                f"protocol {PROTOCOL_VERSION}: flash hardware/conveyor_firmware (make firmware)"
            )
        if self.drum is not None:
            radius_um, counts = round(self.drum[0] * 1e6), int(self.drum[1])
            if (boot.drum_radius_um, boot.counts_per_rev) != (radius_um, counts):
                raise ConveyorError(
                    f"the board on {self.port} was built for a {boot.drum_radius_um} um drum "
                    f"and {boot.counts_per_rev} counts a turn; this cell's belt has "
                    f"{radius_um} um and {counts}: it would measure the belt wrong (build "
                    "and flash the firmware from the cell's drive file: make firmware DRIVE=...)"
                )
        if boot.by_watchdog:
            self.log.append("the conveyor board's last reset was by its watchdog (a hung loop)")
        self.boot = boot
        self.version = f"{boot.name} {boot.version}"
        return self.version

    def home(self, home_q7_m: float, timeout_s: float = 120.0, progress=None) -> None:
        """Runs the board's homing: off the switch if it is open, then towards -q7 at 10
        mm/s until it opens; the board's position is 0 there, which is q7 ``home_q7_m``.
        ``progress(q7_travel_m)`` is called as it goes. Raises
        :class:`ConveyorFaultError` when the board cannot home (its switch does not
        close: a broken wire, none wired; not found within 1 m; any fault on the way),
        :class:`ConveyorError` when it takes longer than ``timeout_s``."""
        if self._serial is None:
            self.open()
        st = self._state_now()
        if st.faults:
            self._refuse_latched(st)
            self._expect_ok("C")
        self._expect_ok("H")
        start = st.pos_m
        deadline = time.monotonic() + timeout_s
        while True:
            st = self._state_now()  # the board's watchdog is fed by these while homing
            if st.faults:
                self._halt()
                raise ConveyorFaultError(
                    f"the conveyor board could not home: {', '.join(flag_names(st.faults))}",
                    st.flags,
                )
            if st.homed:
                break
            if time.monotonic() > deadline:
                self._halt()
                raise ConveyorError(f"the conveyor's homing took more than {timeout_s:.0f} s")
            if progress is not None:
                progress(st.pos_m - start)
            time.sleep(0.05)
        self.home_q7_m = home_q7_m
        self.log.append(f"homed: the switch at q7 = {home_q7_m:.4f} m")

    def _refuse_latched(self, st: BoardState) -> None:
        names = ", ".join(flag_names(st.faults))
        if not self.clear_faults:
            raise ConveyorFaultError(
                f"the conveyor board has a latched fault from before: {names}. Look at "
                "the belt (what stopped it?), then start with --clear-faults",
                st.flags,
            )
        self.log.append(f"cleared the conveyor board's latched fault: {names}")

    def start(self, q7_m: float, q7_min_m: float, q7_max_m: float) -> float:
        """Opens (if needed) and sets the limits, the motor off; :meth:`enable` switches
        it on. Homed (:meth:`home`), the belt is first moved to ``q7_m``; else its
        present position is taken as ``q7_m``. A fault the board latched before is
        refused, naming it (``clear_faults`` clears it). Returns the measured q7 [m]."""
        if self._serial is None:
            self.open()
        st = self._state_now()
        if self.home_q7_m is not None and not st.homed:
            raise ConveyorResetError(
                "the conveyor board lost its home (it reset since homing): home it again"
            )
        if st.faults:
            self._refuse_latched(st)
        self.offset_m = q7_m - st.pos_m if self.home_q7_m is None else self.home_q7_m
        lo = round((q7_min_m - self.offset_m) * 1e6)
        hi = round((q7_max_m - self.offset_m) * 1e6)
        bodies = ["E0", *(["C"] if st.faults else []), f"L,{lo},{hi}"]
        for body in bodies:
            self._expect_ok(body)
        if st.faults:
            st = self._state_now()  # the flags as they are now
            if st.faults:
                names = ", ".join(flag_names(st.faults))
                why = f"the conveyor board's fault does not clear: {names}"
                raise ConveyorFaultError(why, st.flags)
        if self.home_q7_m is not None:
            st = self._move_to(q7_m)
            # where the belt came to rest (within the move's tolerance, 0.2 mm) is q7_m:
            # the run's first reference is then where the belt stands, and the board does
            # not close that residual with a move of its own (which its motor's rule
            # counts as a reversal, holding the run's first move for reversal_min_s
            # while the twin's belt goes)
            self.offset_m = q7_m - st.pos_m
            lo = round((q7_min_m - self.offset_m) * 1e6)
            hi = round((q7_max_m - self.offset_m) * 1e6)
            self._expect_ok(f"L,{lo},{hi}")
        return st.pos_m + self.offset_m

    def _move_to(self, q7_m: float, speed_m_s: float = 0.02, timeout_s: float = 60.0):
        """Moves the (homed) belt to ``q7_m`` at ``speed_m_s`` and switches its motor off
        there; returns the last state."""
        self.enable()
        try:
            q7_from = self.q7_m()
            assert q7_from is not None
            travel = q7_m - q7_from
            ramp_s = abs(travel) / speed_m_s
            t0 = time.monotonic()
            while True:
                t = time.monotonic() - t0
                self.command(q7_from + travel * min(1.0, t / ramp_s if ramp_s > 0 else 1.0))
                q7 = self.q7_m()
                st = self.state
                # arrived when the belt stands within 0.2 mm: switched off while still
                # at the ramp's speed, it would coast on past (0.1-0.6 mm at 20 mm/s)
                if (
                    t > ramp_s
                    and q7 is not None
                    and abs(q7 - q7_m) < 0.2e-3
                    and abs(st.speed_m_s) < _STANDING_M_S
                ):
                    break
                if t > ramp_s + timeout_s:
                    raise ConveyorError(
                        f"the belt did not reach q7 = {q7_m:.4f} m (it is at {q7} m)"
                    )
                time.sleep(self.period_s)
        finally:
            self._halt()
        # the board's motor moved one way: a reversal sooner than reversal_min_s after it
        # would be held at rest while the twin's belt (no reversal behind it) moves
        time.sleep(self.reversal_min_s)
        return self._state_now()

    def enable(self) -> None:
        """Switches the motor on, holding where the belt stands: call it just before the
        first :meth:`command` (the board stops 200 ms after the last valid command)."""
        self._expect_ok("E1")
        self._running = True
        self._last_state_t = time.monotonic()

    # --- the run -----------------------------------------------------------------

    def command(self, q7_ref_m: float) -> BoardState | None:
        """Reads what the board sent since the last call, then sends the next
        reference [m]. Returns the newest state (None before the first)."""
        if not self._running:
            raise ConveyorError("the conveyor is not enabled: ConveyorLink.enable() first")
        now = time.monotonic()
        self._read_available()
        if self.state is not None and self.state.faults:
            self._halt()
            raise ConveyorFaultError(
                f"the conveyor board stopped its motor: {', '.join(flag_names(self.state.faults))}",
                self.state.flags,
            )

        if now - self._last_state_t > self.lost_after_s:
            self._halt()
            raise ConveyorLostError(
                f"no state from the conveyor board for {1000 * (now - self._last_state_t):.0f} "
                f"ms (lost after {1000 * self.lost_after_s:.0f} ms)"
            )
        if self.silent:
            return self.state
        self._seq = (self._seq + 1) % 65536
        self._write(f"R,{self._seq},{round((q7_ref_m - self.offset_m) * 1e6)}")
        return self.state

    def silence(self) -> None:
        """From now on send nothing, read on: the host falls silent, as a hung PC would
        (a fault campaign's; the board's watchdog must stop the belt)."""
        self.silent = True

    def q7_m(self) -> float | None:
        """The newest measured q7 [m]."""
        return None if self.state is None else self.state.pos_m + self.offset_m

    def stop(self) -> None:
        """Disables the motor (best effort: the board stops by itself when silent)."""
        self._halt()

    def read_state(self) -> BoardState:
        """The board's state now, asked (``S``; it moves nothing)."""
        if self._serial is None:
            raise ConveyorLostError("the conveyor's port is not open")
        return self._state_now()

    def diagnostics(self) -> Diagnostics | None:
        """The board's counters (encoder errors, replies it dropped, lines it refused);
        None when it does not answer."""
        if self._serial is None:
            return None
        try:
            fields = self._request("D", lambda f: f[0] == "D")
            return None if fields is None else parse_diagnostics(fields)
        except (ConveyorError, ProtocolError):
            return None

    def close(self) -> None:
        if self._serial is not None:
            self._halt()
            self._serial.close()
            self._serial = None

    # --- lines -------------------------------------------------------------------

    def _halt(self) -> None:
        if self._serial is None:
            return
        self._running = False
        with contextlib.suppress(ConveyorLostError):  # gone: it stops by itself
            self._write("E0")

    def _write(self, body: str) -> None:
        import serial

        try:
            self._serial.write(frame(body))
        except (serial.SerialException, OSError) as e:
            raise ConveyorLostError(f"the conveyor's port failed: {e}") from e
        self.stats.sent += 1
