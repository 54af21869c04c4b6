"""An emulator of the CR750-D in real-time external control: a UDP server that answers
MXT packets as the controller does, with faults tests can switch on.

What it models: the start / move / end sequence; joint targets checked against the
controller's joint ranges and against what a joint can move in one period (an alarm
stops it: it answers no more, as the real controller drops out of the mode); a servo lag
(first order) between the commanded and the feedback joints; and the reply's counters as
Mitsubishi's Ethernet manual has them (SPEC section 8): CCount is the controller's own
count of communications, from a start value of its own (by default an arbitrary one, as
a program that kept its Mxt running between PC sessions leaves it), wrapping at 2^32,
never an echo of the PC's; TCount counts the communications that could not be made: each
controller period that passed without a command once real-time control has begun (with
MXTTOUT not -1), wrapping at 2^16. A command's time is when it reached the controller: the
kernel's receive timestamp (SO_TIMESTAMPNS), not when this emulator's thread got round to
it: a real controller has its own processor, and this one's scheduling must not count as
the PC's lateness.

Faults: every n-th reply lost, replies late by a delay, a joint stuck where it is, an
offset on a joint's feedback (a bad calibration).
"""

from __future__ import annotations

import collections
import math
import random
import socket
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from hardware.mxt import (
    CMD_END,
    CMD_MOVE,
    CMD_NONE,
    TYPE_JOINT,
    MxtPacket,
    PacketError,
    joints_to_dat,
)
from hardware.realtime import EMULATOR_PRIORITY, make_process_realtime

__all__ = ["EmulatorFaults", "MelfaEmulator"]

_GRID_FIT_COMMANDS = 20  # commands the controller's cycle grid is fitted to
_SO_TIMESTAMPNS = 35  # Linux's (socket does not name it); its cmsg type is the same
_TIMESPEC = struct.Struct("@qq")
_OFFSET_KEEP_S = 1.0  # the two clocks' offset taken anew this often
_OFFSET_TRIES = 5
_OFFSET_SPREAD_S = 2e-5  # a pair of reads this close is good enough


@dataclass
class EmulatorFaults:
    """Faults to inject (change them while it runs).

    Attributes:
        drop_every: Lose every n-th reply (0: none).
        drop_next: Lose the next n replies (a burst; counts down as they go).
        loss_rate: Lose each reply with this probability (a real network's: about one
            in a thousand), drawn from the emulator's seeded generator.
        miss_every: Every n-th command, count one communication as not made in TCount
            (as if the controller's period had passed without it; 0: never).
        late_s: Delay every reply by this [s].
        stuck_joint: Index 0..5 of a joint whose feedback no longer moves (None: none).
        offset_rad: Offsets added to the feedback joints [rad].
        after_packets: The faults act only once this many packets have come in (so a
            test can place a fault in the middle of a run, deterministically).
    """

    drop_every: int = 0
    drop_next: int = 0
    loss_rate: float = 0.0
    miss_every: int = 0
    late_s: float = 0.0
    stuck_joint: int | None = None
    offset_rad: list[float] = field(default_factory=lambda: [0.0] * 6)
    after_packets: int = 0


class MelfaEmulator:
    """The controller on 127.0.0.1 (a background thread); use as a context manager.

    Args:
        J_start_rad: Joint positions at power-up [rad].
        J_min_rad, J_max_rad: The controller's joint ranges [rad].
        qd_max_rad_s: Joint speeds [rad/s]; a target further than speed x period from
            the last one is an alarm.
        period_s: The controller's period [s] (7.1 ms on the CR750).
        lag_s: Time constant of the servo lag [s].
        port: UDP port (0: any free one; see :attr:`address`).
        realtime: Answer from a SCHED_FIFO thread where the OS permits (a real
            controller does not share the PC's cores; a test's busy machine must not
            delay the emulator's replies more than a network would).
        ccount_start: CCount of the first reply (None: an arbitrary value drawn from
            ``seed``).
        count_misses: TCount counts the periods without a command (MXTTOUT not -1).
        cycle_phase: Where in the controller's cycle the first command arrives, as a
            fraction of the period: a command may come up to (1 - cycle_phase) periods
            late before a cycle goes without one. (A real controller's clock drifts
            against the PC's, so over a long run every phase comes round.)
        seed: For the arbitrary start value.
    """

    def __init__(
        self,
        J_start_rad: Sequence[float],
        J_min_rad: Sequence[float],
        J_max_rad: Sequence[float],
        qd_max_rad_s: Sequence[float],
        period_s: float = 0.0071,
        lag_s: float = 0.01,
        port: int = 0,
        realtime: bool = True,
        ccount_start: int | None = None,
        count_misses: bool = True,
        cycle_phase: float = 0.1,
        seed: int = 7,
    ) -> None:
        self.realtime = realtime
        if ccount_start is None:
            ccount_start = random.Random(seed).randrange(1 << 32)
        self._rng = random.Random(seed + 1)  # the faults' draws
        self.ccount_start = ccount_start & 0xFFFFFFFF
        self.ccount = self.ccount_start  # the next reply's
        self.tcount = 0
        self.count_misses = count_misses
        if not 0.0 <= cycle_phase < 1.0:
            raise ValueError(f"cycle_phase: expected a fraction in [0, 1), got {cycle_phase}")
        self.cycle_phase = cycle_phase
        self._grid_s: float | None = None  # when the controller's cycle 0 began
        self._offset: float | None = None  # the realtime clock less the monotonic
        self._offset_at = 0.0
        self._last_cycle = 0
        self.J = list(J_start_rad)
        self.J_cmd = list(J_start_rad)
        self.J_min, self.J_max = list(J_min_rad), list(J_max_rad)
        self.step_max = [v * period_s * 1.05 for v in qd_max_rad_s]
        self.period_s = period_s
        self._blend = 1.0 - math.exp(-period_s / lag_s) if lag_s > 0 else 1.0
        self.faults = EmulatorFaults()
        self.alarm: str | None = None
        self.active = False
        self.received = self.replied = self.dropped = self.garbage = 0
        self.commands: collections.Counter[int] = collections.Counter()  # packets by Command
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", port))
        self._sock.settimeout(0.05)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            self.kernel_timestamps = True
        except OSError:  # not Linux: the time this thread reads the packet
            self.kernel_timestamps = False
        self.address = self._sock.getsockname()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="melfa-emulator", daemon=True)

    def start(self) -> MelfaEmulator:
        """Start answering (a background thread); returns itself."""
        self._thread.start()
        return self

    def __enter__(self) -> MelfaEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self._sock.close()

    def _serve(self) -> None:
        if self.realtime:
            make_process_realtime(0, EMULATOR_PRIORITY + 5)  # the loop waits on its replies
        while not self._stop.is_set():
            try:
                data, ancillary, _flags, peer = self._sock.recvmsg(2048, 64)
            except TimeoutError:
                continue
            except OSError:
                return
            arrived = self._arrival(ancillary)
            self.received += 1
            try:
                packet = MxtPacket.decode(data)
            except PacketError:
                self.garbage += 1
                continue
            reply = self._handle(packet, arrived)
            if reply is None:
                continue
            f = self.faults
            faulty = self.received > f.after_packets
            if faulty and (
                (f.drop_every and self.received % f.drop_every == 0)
                or (f.loss_rate and self._rng.random() < f.loss_rate)
                or f.drop_next > 0
            ):
                f.drop_next = max(f.drop_next - 1, 0)
                self.dropped += 1
                continue
            if faulty and f.late_s > 0:
                time.sleep(f.late_s)
            try:
                self._sock.sendto(reply.encode(), peer)
                self.replied += 1
            except OSError:
                return

    def _arrival(self, ancillary: list[tuple[int, int, bytes]]) -> float:
        """When the datagram reached this host, on the monotonic clock [s]."""
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= 16:
                sec, nsec = _TIMESPEC.unpack_from(data)
                # the stamp is on the realtime clock: moved onto the monotonic one
                return sec + nsec * 1e-9 - self._clock_offset()
        return time.monotonic()

    def _clock_offset(self) -> float:
        """The realtime clock less the monotonic one [s], kept for a second. Read between
        two monotonic reads, the closest of a few tries: a single pair of reads, this
        thread preempted or kept from the interpreter's lock between them, would move every
        arrival it converts by that delay (a command on time counted as a miss)."""
        now = time.monotonic()
        if self._offset is not None and now - self._offset_at < _OFFSET_KEEP_S:
            return self._offset
        best = None
        for _ in range(_OFFSET_TRIES):
            before = time.monotonic()
            real = time.clock_gettime(time.CLOCK_REALTIME)
            after = time.monotonic()
            if best is None or after - before < best[0]:
                best = (after - before, real - 0.5 * (before + after))
            if after - before < _OFFSET_SPREAD_S:
                break
        self._offset, self._offset_at = best[1], now
        return self._offset

    def _handle(self, p: MxtPacket, arrived: float) -> MxtPacket | None:
        self.commands[p.command] += 1
        if self.alarm is not None:
            return None  # an alarm ends real-time control: nothing answers any more
        self._count_misses(p, arrived)
        if p.command == CMD_MOVE and p.send_type == TYPE_JOINT:
            target = list(p.joints()[:6])
            for j in range(6):
                if not self.J_min[j] <= target[j] <= self.J_max[j]:
                    self.alarm = f"J{j + 1} target {target[j]:+.4f} rad outside its range"
                    return None
                if abs(target[j] - self.J_cmd[j]) > self.step_max[j]:
                    self.alarm = f"J{j + 1} target jumps {target[j] - self.J_cmd[j]:+.4f} rad"
                    return None
            self.J_cmd = target
            self.active = True
        elif p.command == CMD_END:
            self.active = False
        elif p.command != CMD_NONE:
            return None
        faulty = self.received > self.faults.after_packets
        stuck = self.faults.stuck_joint if faulty else None
        for j in range(6):
            if j != stuck:
                self.J[j] += (self.J_cmd[j] - self.J[j]) * self._blend
        offset = self.faults.offset_rad if faulty else [0.0] * 6
        fb = [v + o for v, o in zip(self.J, offset, strict=True)]
        reply = MxtPacket(
            command=p.command,
            send_type=p.recv_type,
            recv_type=p.recv_type,
            dat=joints_to_dat(fb),
            tcount=self.tcount,
            ccount=self.ccount,
        )
        self.ccount = (self.ccount + 1) & 0xFFFFFFFF
        return reply

    def _count_misses(self, p: MxtPacket, now: float) -> None:
        """TCount: the controller's cycles that went by without a command. Its cycles run
        on a grid of its own, laid so that the PC's commands, as they come on time, arrive
        ``cycle_phase`` of a period into a cycle (the grid is fitted to the earliest of
        the first commands: a late one does not set it); a command later than the end
        of the cycle after the last one's leaves that cycle without one (``now``: when
        the command arrived)."""
        if p.command != CMD_MOVE:
            self._grid_s = None
            return
        P = self.period_s
        if self._grid_s is None:
            self._grid_s, self._first_s, self._fit = now - self.cycle_phase * P, now, 0
            self._last_cycle = 0
            return
        if self._fit < _GRID_FIT_COMMANDS:  # the earliest phase of the first commands
            self._fit += 1
            k = round((now - self._first_s) / P)
            self._grid_s = min(self._grid_s, now - k * P - self.cycle_phase * P)
        cycle = math.floor((now - self._grid_s) / P)
        missed = cycle - self._last_cycle - 1 if self.count_misses else 0
        f = self.faults
        if f.miss_every and self.received > f.after_packets:
            missed += self.received % f.miss_every == 0
        if missed > 0 and self._fit >= _GRID_FIT_COMMANDS:
            self.tcount = (self.tcount + missed) & 0xFFFF
        self._last_cycle = max(cycle, self._last_cycle)
