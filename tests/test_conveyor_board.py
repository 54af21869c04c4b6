"""The conveyor's real firmware on the emulated ATmega328P (simavr), its real protocol
over a real pty, and the real driver, together; the belt's truth comes from the
emulator's model. Runs in real time, as the board would."""

import random
import time

import pytest

from hardware.clock import PeriodClock
from hardware.conveyor import (
    ConveyorFaultError,
    ConveyorLostError,
    ConveyorResetError,
)
from hardware.conveyor_drive import load_conveyor_drive
from hardware.conveyor_protocol import FLAG_WATCHDOG, frame, parse_line, parse_state
from hardware.realtime import realtime_section

from .conveyorboard import DT, M_PER_COUNT, drive, started
from .machine import real_time

BELT = load_conveyor_drive()  # the drive the firmware was built for


def test_boot_line_version_and_start(board):
    emu, link = board
    assert link.open() == "twincell-conveyor 2.0.0"
    # opening the port reset the board, as the Nano's DTR does
    assert [cause for _, cause in emu.resets] == ["power on", "port opened"]
    assert link.start(0.1, -0.3, 0.4) == pytest.approx(0.1)
    assert link.offset_m == pytest.approx(0.1)


def test_step_is_run_within_the_acceleration_limit_and_settles(board):
    """A 10 mm step from the host: the firmware's motor rule runs it as a ramp within the
    drive's acceleration (its reference at 70 % of accel_max_m_s2, 0.175 m/s^2: 10 mm in
    2 sqrt(0.01 / 0.175) = 0.48 s, half way at 0.24 s), and the belt settles on it."""
    emu, link = board
    started(link)
    t0 = emu.truth().t_s
    rows = drive(link, emu, lambda t: 0.010 if t >= 0.1 else 0.0, 1.6)
    late = [r for r in rows if r[0] >= 1.0]
    assert all(abs(meas - 0.010) <= 2 * M_PER_COUNT for _, _, meas, _ in late)
    assert all(abs(x - 0.010) <= 0.3e-3 for *_, x in late)
    peak = max(x for *_, x in rows)
    assert peak < 0.0115  # overshoot under 15 %
    # a ramp, not the old slew at the speed limit (half way in 0.05 s): half way no
    # sooner than 0.2 s after the step
    t_step = next(r[0] for r in rows if r[1] > 0.0)
    t_half = next(r[0] for r in rows if r[3] is not None and r[3] >= 0.005)
    assert t_half - t_step >= 0.2, t_half - t_step
    # the belt's own acceleration (the model's speed, over 50 ms) within the drive's limit
    hist = [h for h in emu.history if h.t_s > t0]
    accel, j = [], 0
    for b in hist:
        while b.t_s - hist[j + 1].t_s >= 0.05:
            j += 1
        if b.t_s - hist[j].t_s >= 0.05:
            accel.append(abs(b.v_m_s - hist[j].v_m_s) / (b.t_s - hist[j].t_s))
    print(f"step: half way {t_half - t_step:.3f} s, peak acceleration {max(accel):.3f} m/s^2")
    assert max(accel) <= BELT.accel_max_m_s2
    # the position read through the protocol is the model's belt to within a count
    assert abs(late[-1][2] - late[-1][3]) <= 1.5 * M_PER_COUNT


def test_ramp_at_the_cells_speed_is_tracked(board):
    """12.5 mm/s, the paper's conveyor speed, for 2 s. Each state line names the last
    reference the board had (its seq): the error is taken against that one, so the
    host's timing does not enter it."""
    emu, link = board
    real_time(lambda: _ramp(emu, link))


def _ramp(emu, link):
    started(link)
    v = 0.0125
    sent = {}
    states = []
    with realtime_section(lock_memory=False):
        clock = PeriodClock(DT)
        clock.start()
        for k in range(round(2.2 / DT)):
            ref = v * max(0.0, k * DT - 0.1)
            st = link.command(ref)
            sent[link._seq] = ref
            if st is not None and k * DT >= 0.4:
                states.append(st)
            clock.wait()
    assert len(states) > 200
    errors = [sent[st.seq] - (st.pos_m + link.offset_m) for st in states]
    # The PI's following error: (back EMF + friction) / kp = 0.17 mm at 12.5 mm/s (its
    # integral takes it away with kp / kI = 33 s), and a count (0.05 mm): 0.19-0.26 mm
    # here. Bounded at 0.4 mm: on a loaded machine the emulator runs behind the wall
    # clock, and the board sees the host's ramp as a steeper one (0.30 mm seen).
    print(f"ramp: error {1e3 * min(errors):.3f} to {1e3 * max(errors):.3f} mm")
    assert 0.0 < max(errors) < 0.4e-3
    assert min(errors) > -0.1e-3  # it never runs ahead
    # held at the end: the belt itself (the model's truth) is where the board says
    end = sent[link._seq]
    rows = drive(link, emu, lambda t: end, 0.5)
    _, _, measured, x = rows[-1]
    assert abs(x - measured) <= 1.5 * M_PER_COUNT
    assert abs(x - end) < 0.2e-3


def test_host_silence_stops_the_motor_within_the_watchdog(board):
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.02 * min(t, 0.4), 0.4)  # moving at 20 mm/s
    last_command = emu.truth().t_s
    time.sleep(0.6)  # silence
    history = list(emu.history)
    after = [h for h in history if h.t_s > last_command]
    stopped = next(h.t_s for h in after if h.U_V == 0.0)
    assert stopped - last_command < 0.2 + 0.03  # watchdog 200 ms, plus a period or so
    assert abs(history[-1].v_m_s) < 1e-3
    # the next reply carries the flag: the period after that, the link says so
    with pytest.raises(ConveyorFaultError, match="watchdog") as e:
        drive(link, emu, lambda t: 0.0, 0.2)
    assert e.value.flags & FLAG_WATCHDOG


def _exchange(ser, line, timeout_s=0.5):
    ser.write(line)
    deadline = time.monotonic() + timeout_s
    buf = b""
    while b"\n" not in buf and time.monotonic() < deadline:
        buf += ser.read(64)
    return buf


def test_fuzzed_lines_never_move_the_motor(board):
    """Random bytes, valid bodies with bad checksums, overlong lines, references out of
    range: each is answered with an E line and nothing moves. The board stays enabled
    (valid references to where it stands keep its watchdog fed)."""
    emu, link = board
    started(link)
    ser = link._serial
    rng = random.Random(8)
    alphabet = bytes(range(1, 128)).replace(b"\n", b"")
    bad_lines = []
    for k in range(160):
        kind = k % 4
        if kind == 0:  # noise
            bad_lines.append(bytes(rng.choice(alphabet) for _ in range(rng.randint(1, 38))))
        elif kind == 1:  # a valid reference far away, one byte changed
            good = bytearray(frame(f"R,{k},{rng.randint(-300000, 400000)}")[:-1])
            i = rng.randrange(len(good))
            good[i] = rng.choice([c for c in alphabet if c != good[i]])
            bad_lines.append(bytes(good))
        elif kind == 2:  # overlong
            bad_lines.append(b"R,1," + b"1" * rng.randint(40, 60) + b"*00")
        else:  # well framed, not acceptable
            body = rng.choice(["R,1,500000", "R,70000,0", "L,5,1", "R,1", "Q", "R,1,0,0", "C"])
            bad_lines.append(frame(body)[:-1])
    x0 = emu.truth().x_m
    n0 = len(emu.history)
    replies = []
    for n, bad in enumerate(bad_lines):
        line = bad.rstrip(b"\r") + b"\n"
        if not bad.rstrip(b"\r"):
            continue
        replies.append((bad, _exchange(ser, line)))
        if n % 5 == 0:
            reply = _exchange(ser, frame(f"R,{n},0"))
            assert parse_line(reply)[0] == "S"
    for bad, reply in replies:
        fields = parse_line(reply)
        assert fields[0] == "E", (bad, reply)
    state = parse_state(parse_line(_exchange(ser, frame("S"))))
    assert state.enabled and not state.faults
    during = emu.history[n0:]
    assert len(during) > 100
    assert max(abs(h.x_m - x0) for h in during) < 2 * M_PER_COUNT
    assert max(abs(h.U_V) for h in during) < 1.0


def test_a_reset_mid_run_is_detected_and_the_motor_is_stopped(board):
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.0125 * t, 0.3)
    emu.reset_board()
    with pytest.raises(ConveyorResetError):
        drive(link, emu, lambda t: 0.004 + 0.0125 * t, 1.0)
    time.sleep(0.05)
    assert emu.truth().U_V == 0.0
    assert emu.resets[-1][1] == "signal"


def test_a_board_that_disappears_is_detected(board):
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.0, 0.1)
    emu.unplug()
    with pytest.raises(ConveyorLostError):
        drive(link, emu, lambda t: 0.0, 1.0)
