"""The MXT packet, the PC-side link and the controller emulator, over real UDP on
127.0.0.1 (every loop bounded)."""

from __future__ import annotations

import math
import socket
import struct
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.clock import PeriodClock
from hardware.melfa import LinkLostError, MelfaLink
from hardware.melfa_emulator import MelfaEmulator
from hardware.mxt import (
    CMD_MOVE,
    PACKET_SIZE,
    TYPE_FB_JOINT,
    TYPE_JOINT,
    MxtPacket,
    PacketError,
    joints_to_dat,
)
from hardware.realtime import realtime_section

from .machine import real_time, timing

J0 = [0.1, 0.2, 1.0, 0.0, 0.5, 0.0]
J_MIN = [math.radians(v) for v in (-240, -120, 0, -200, -120, -360)]
J_MAX = [math.radians(v) for v in (240, 120, 160, 200, 120, 360)]
SPEEDS = [math.radians(v) for v in (300, 150, 300, 450, 450, 720)]  # RV-2FR, SPEC 8


def _emulator(**kw) -> MelfaEmulator:
    return MelfaEmulator(J0, J_MIN, J_MAX, SPEEDS, **kw)


def test_packet_layout_is_the_controllers():
    p = MxtPacket(
        command=CMD_MOVE,
        send_type=TYPE_JOINT,
        recv_type=TYPE_FB_JOINT,
        tcount=0x0102,
        ccount=0x11223344,
        dat=joints_to_dat([1.5, -2.0]),
        slots=((8, 0, bytes(40)), (0, 0, bytes(40)), (11, 7, bytes(range(40)))),
    )
    raw = p.encode()
    assert len(raw) == PACKET_SIZE == 196
    assert raw[0:2] == b"\x01\x00" and raw[2:4] == b"\x02\x00" and raw[4:6] == b"\x08\x00"
    assert struct.unpack_from("<2f", raw, 8) == (1.5, -2.0)
    assert raw[58:60] == b"\x02\x01" and raw[60:64] == b"\x44\x33\x22\x11"
    assert raw[64:66] == b"\x08\x00" and raw[152:154] == b"\x0b\x00" and raw[154:156] == b"\x07\x00"
    assert raw[156:196] == bytes(range(40))
    assert MxtPacket.decode(raw) == p


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from([0, 1, 255]),
    st.integers(0, 11),
    st.integers(0, 11),
    st.lists(st.floats(-10, 10, width=32), min_size=8, max_size=8),
    st.integers(0, 2**32 - 1),
)
def test_packets_round_trip(cmd, send_type, recv_type, joints, ccount):
    p = MxtPacket(cmd, send_type, recv_type, dat=joints_to_dat(joints), ccount=ccount)
    q = MxtPacket.decode(p.encode())
    assert q == p and list(q.joints()) == joints


@settings(max_examples=500, deadline=None)
@given(st.binary(min_size=0, max_size=400))
def test_garbage_never_crashes_the_decoder(data):
    """Any bytes: a PacketError, or a packet that encodes back to exactly those bytes."""
    try:
        packet = MxtPacket.decode(data)
    except PacketError:
        return
    assert packet.encode() == data


def test_link_follows_the_emulator_and_counts_lost_packets():
    with _emulator() as emu, MelfaLink(*emu.address) as link:
        assert link.start() == pytest.approx(J0, abs=1e-6)
        for k in range(150):
            fb = link.move([J0[0] + 0.001 * k, *J0[1:]])
        assert fb[0] == pytest.approx(J0[0] + 0.149, abs=0.005)  # the servo lags a little
        assert link.stats.lost == 0 and link.stats.received == 151
        emu.faults.drop_every = 4
        for _ in range(40):
            link.move(fb)
        assert link.stats.lost == 10
        # Garbage sent to the emulator does not stop it.
        emu.faults.drop_every = 0
        link._sock.sendto(b"\x00" * 17, emu.address)
        assert link.move(fb) is not None
        assert emu.garbage == 1


class _FakeController:
    """A controller stand-in on 127.0.0.1 that the test drives by hand: it answers each
    request with the replies it is given (ccount and tcount of its own), from a thread
    that ends within a bounded time."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(1.0)
        self.address = self.sock.getsockname()

    def reply(self, to, J, ccount, tcount=0):
        p = MxtPacket(
            1, TYPE_FB_JOINT, TYPE_FB_JOINT, dat=joints_to_dat(J), ccount=ccount, tcount=tcount
        )
        self.sock.sendto(p.encode(), to)

    def answer_next(self, replies):
        """In a thread: wait for one request, then send ``replies`` back to back."""

        def run():
            try:
                _, peer = self.sock.recvfrom(2048)
            except TimeoutError:
                return
            for J, ccount, tcount in replies:
                self.reply(peer, J, ccount, tcount)

        th = threading.Thread(target=run, daemon=True)
        th.start()
        return th

    def forget(self):
        """Drop the requests queued unanswered."""
        self.sock.setblocking(False)
        try:
            while True:
                self.sock.recvfrom(2048)
        except BlockingIOError:
            pass
        finally:
            self.sock.settimeout(1.0)

    def close(self):
        self.sock.close()


def test_a_reply_is_taken_whatever_its_counter_and_the_newest_wins():
    """The controller's CCount is its own (here near its wrap, and unrelated to how many
    requests the link sent): every reply in the wait counts; replies queued before a
    request are stale and counted late; of two in one wait the newest is the feedback."""
    fake = _FakeController()
    link = MelfaLink(*fake.address, period_s=0.0071)
    try:
        th = fake.answer_next([([0.1] * 6, 2**32 - 1, 5)])
        assert link.move([0.0] * 6) == pytest.approx([0.1] * 6)
        th.join(2.0)
        assert link.last_reply.ccount == 2**32 - 1
        # two replies to one request: the second, newer one is this period's
        th = fake.answer_next([([0.2] * 6, 0, 5), ([0.3] * 6, 1, 7)])
        fb = link.move([0.0] * 6)
        th.join(2.0)
        # the newest, when both had come by the end of the wait; else the first, and the
        # second is drained before the next request (late)
        newest = fb == pytest.approx([0.3] * 6)
        assert newest or fb == pytest.approx([0.2] * 6)
        time.sleep(0.005)
        fake.reply(link.local, [0.9] * 6, 2, 7)  # a stale one, queued before a request
        time.sleep(0.005)
        th = fake.answer_next([([0.4] * 6, 3, 7)])
        assert link.move([0.0] * 6) == pytest.approx([0.4] * 6)
        th.join(2.0)
        assert link.stats.received == 3 and link.stats.lost == 0
        assert link.stats.late == (2 if newest else 1)  # one per period that had any
        assert link.stats.controller_misses == 2  # TCount went 5 -> 7
        assert link.last_reply.ccount == 3
    finally:
        link.close()
        fake.close()


def test_a_silent_controller_is_a_lost_packet_and_the_run_goes_on():
    fake = _FakeController()
    link = MelfaLink(*fake.address, period_s=0.0071, max_lost=3)
    try:
        assert link.move([0.0] * 6) is None  # nothing came in two periods
        assert link.stats.lost == 1 and link.stats.lost_in_row == 1
        fake.forget()  # that request stays unanswered
        th = fake.answer_next([([0.5] * 6, 77, 0)])
        assert link.move([0.0] * 6) == pytest.approx([0.5] * 6)
        th.join(2.0)
        assert link.stats.lost_in_row == 0
        with pytest.raises(LinkLostError, match="3 packets lost in a row"):
            for _ in range(3):
                link.move([0.0] * 6)
        assert link.ended
    finally:
        link.close()
        fake.close()


def test_the_emulator_counts_as_the_manual_says():
    """Its own CCount from a start value (here near the wrap), one per reply; TCount
    rises by the controller periods that went by without a command (the test's loop
    under SCHED_FIFO, as the lockstep's: see tests/machine.py)."""

    def check():
        with _emulator(ccount_start=2**32 - 2) as emu, MelfaLink(*emu.address) as link:
            link.start()
            assert link.last_reply.ccount == 2**32 - 2
            link.move(J0)
            assert link.last_reply.ccount == 2**32 - 1
            link.move(J0)
            assert link.last_reply.ccount == 0  # wrapped
            clock = PeriodClock(0.0071)  # commands on time for a while (its grid fits them)
            clock.start()
            for _ in range(30):
                clock.wait()
                link.move(J0)
            assert link.last_reply.tcount == 0
            for _ in range(3):  # three periods without a command, then one
                clock.wait()
            clock.wait()
            link.move(J0)
            assert link.last_reply.tcount == 3 and link.stats.controller_misses == 3

    with realtime_section(lock_memory=False):
        real_time(check)


def test_the_emulator_times_commands_by_their_arrival_not_by_its_own_thread():
    """Commands sent on time, while the emulator's thread falls ever further behind (each
    reply delayed by two periods): it counts no miss, because a command's time is when
    it reached the host (the kernel's stamp), as a controller with its own processor
    sees it; its own slowness shows only as replies that come late."""
    P = 0.0071

    def check():
        with _emulator() as emu, MelfaLink(*emu.address) as link:
            link.start()
            time.sleep(0.1)  # the kernel's timestamps switch on shortly after being asked
            emu.faults.late_s = 2 * P
            clock = PeriodClock(P)
            clock.start()
            for _ in range(60):
                clock.wait()
                link.move(J0, timeout_s=0.0005)
            assert not clock.overruns and clock.missed == 0
            for _ in range(400):  # until it has answered all (about 0.4 s behind)
                if emu.replied >= link.stats.sent:
                    break
                time.sleep(0.005)
            assert emu.kernel_timestamps and emu.replied == link.stats.sent
            assert emu.tcount == 0

    with realtime_section(lock_memory=False):
        real_time(check)


def test_replies_lost_now_and_then_are_counted_and_the_link_goes_on():
    """One reply in a hundred lost at random: each is a lost period, none ends the link
    (a reply the emulator sent that a stall of the machine's kept past the link's wait is
    counted lost too: the machine's timing)."""

    def check():
        with _emulator() as emu, MelfaLink(*emu.address) as link:
            link.start()
            emu.faults.loss_rate = 0.01
            for _ in range(600):
                link.move(J0)
            assert emu.dropped > 0 and link.stats.lost >= emu.dropped
            assert link.stats.received + link.stats.lost == link.stats.sent
            assert not link.ended
            extra = link.stats.lost - emu.dropped
            timing(extra == 0, f"{extra} replies came after the link's wait")

    real_time(check)


def test_replies_from_another_address_are_ignored():
    with _emulator() as emu, MelfaLink(*emu.address) as link:
        link.start()
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.bind(("127.0.0.1", 0))
        try:
            fake = MxtPacket(command=1, recv_type=TYPE_FB_JOINT, dat=joints_to_dat([9.0] * 6))
            for _ in range(3):
                stranger.sendto(fake.encode(), link.local)
            fb = link.move(J0)
        finally:
            stranger.close()
        assert fb is not None and abs(fb[0] - 9.0) > 1
        assert link.stats.foreign == 3


def test_a_jump_alarms_the_controller_and_the_link_ends_safely():
    with _emulator() as emu, MelfaLink(*emu.address, max_lost=5) as link:
        link.start()
        with pytest.raises(LinkLostError, match="lost in a row"):
            for _ in range(10):
                link.move([J0[0] + 0.5, *J0[1:]])  # 0.5 rad in one period
        assert emu.alarm is not None and "jumps" in emu.alarm
        assert link.ended


def test_stuck_joint_and_offset_show_in_the_feedback():
    with _emulator(lag_s=0.0) as emu, MelfaLink(*emu.address) as link:
        link.start()
        emu.faults.stuck_joint = 1
        emu.faults.offset_rad = [0.0, 0.0, 0.0, 0.01, 0.0, 0.0]
        target = [J0[0], J0[1] + 0.002, *J0[2:]]
        fb = link.move(target)
        assert fb[1] == pytest.approx(J0[1], abs=1e-6)  # stuck where it was
        assert fb[3] == pytest.approx(J0[3] + 0.01, abs=1e-6)  # a bad calibration


_SENDER = """
import sys, time
sys.path.insert(0, {root!r})
from hardware.clock import PeriodClock
from hardware.melfa import MelfaLink
from hardware.realtime import realtime_section
with realtime_section(lock_memory=False), MelfaLink({host!r}, {port}) as link:
    link.start()
    time.sleep(0.1)
    clock = PeriodClock(0.0071)
    clock.start()
    for _ in range(300):
        clock.wait()
        link.move({joints!r}, timeout_s=0.0005)
    print(max((late for _, late in clock.late), default=0.0), clock.missed, link.stats.sent)
"""


def test_the_emulator_s_own_lock_waits_do_not_make_commands_on_time_late():
    """Commands on time from another process, while a thread of the emulator's process
    hogs the interpreter's lock in long C calls (so the emulator's thread waits for it at
    any point of its work): no miss counted. The arrival's kernel stamp is converted
    between the two clocks by an offset read between two monotonic reads, so a wait of
    this thread's between two reads moves no arrival (with a single pair of reads, every
    wait that fell between them did: a command on time counted as a miss)."""
    import subprocess
    import sys
    from pathlib import Path

    def check():
        stop = threading.Event()

        def hog() -> None:
            while not stop.is_set():
                sum(range(300_000))  # a few ms in C, holding the lock

        interval = sys.getswitchinterval()
        with _emulator() as emu:
            thread = threading.Thread(target=hog, daemon=True)
            sys.setswitchinterval(1e-5)  # (the lock asked back at once, at any point)
            thread.start()
            try:
                root = str(Path(__file__).resolve().parents[1])
                script = _SENDER.format(root=root, host=emu.address[0], port=emu.address[1],
                                        joints=J0)  # fmt: skip
                done = subprocess.run(
                    [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
                )
                assert done.returncode == 0, done.stderr
                latest, missed, sent = done.stdout.split()
                latest, missed, sent = float(latest), int(missed), int(sent)
                for _ in range(1500):  # until it has read them all (the hog still on)
                    if emu.received >= sent:
                        break
                    time.sleep(0.01)
            finally:
                stop.set()
                thread.join(5)
                sys.setswitchinterval(interval)
            assert emu.received >= sent, (emu.received, sent)
            # (a miss counted for a command the sender sent later than half a period is
            # the sender's, the machine's timing; late ones that counted none: passed)
            if emu.tcount:
                late = latest >= 0.5 * 0.0071 or missed
                timing(not late, f"the sender was late: {done.stdout}")
            assert emu.tcount == 0, (emu.tcount, emu.received, sent)

    real_time(check)
