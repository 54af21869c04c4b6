"""The conveyor board's guards on the emulated board (the real firmware on simavr, a model
of the motor and belt on its pins, its UART behind a pty), each against the fault it is
for: a flood of serial input, a hung sketch, a cut encoder, a jammed belt, encoder noise,
an uptime of weeks; and the host driver's checks of what the board answers."""

from __future__ import annotations

import time

import pytest

from hardware.conveyor import ConveyorError, ConveyorFaultError, ConveyorLink, ConveyorResetError
from hardware.conveyor_emulator import ConveyorEmulator
from hardware.conveyor_protocol import (
    FLAG_ENCODER,
    FLAG_FOLLOWING,
    FLAG_STALL,
    FLAG_WATCHDOG,
    frame,
    parse_boot,
)

from .conveyorboard import DT, drive, started
from .machine import real_time

WATCHDOG_S = 0.2  # the board's host watchdog (config.h)


def _motor_off_after(emu, t0_s: float) -> float | None:
    """Seconds after ``t0_s`` (emulated) from which the driver's output stays 0 V to the
    end of the record; None when it never does."""
    after = [h for h in emu.history if h.t_s > t0_s]
    last_on = max((h.t_s for h in after if h.U_V != 0.0), default=t0_s)
    if after and after[-1].U_V != 0.0:
        return None
    return last_on - t0_s


def _saturated_span(emu, t0_s: float) -> float | None:
    """How long the driver's output was at the supply's full voltage (either way) after
    ``t0_s`` before it went to 0 V and stayed there [s], from the emulator's truth (a
    sample every few ms): from the last sample before the saturation to the first after
    it (so never shorter than it was); None when it never was, or never went off."""
    supply = emu.belt.supply_V
    after = [h for h in emu.history if h.t_s > t0_s]
    before = None  # the last sample not saturated, before the run of saturated ones
    for a, b in zip(after, after[1:], strict=False):
        if abs(b.U_V) >= 0.999 * supply and abs(a.U_V) < 0.999 * supply:
            before = a.t_s
        elif (
            b.U_V == 0.0
            and abs(a.U_V) >= 0.999 * supply
            and before is not None
            and all(h.U_V == 0.0 for h in after if h.t_s >= b.t_s)
        ):
            return b.t_s - before
    return None


def _moving(link, emu, speed_m_s: float, duration_s: float) -> float:
    """Drives a ramp at ``speed_m_s`` for ``duration_s``; returns the emulated time of the
    last command."""
    drive(link, emu, lambda t: speed_m_s * t, duration_s)
    return emu.truth().t_s


def test_a_flood_of_short_lines_stops_the_motor_within_the_watchdog(board):
    """After a move, the host falls silent and a flood of short garbage lines (``x``) is
    written through its open port at full speed for 2 s: the sketch goes on running its
    control step (a bounded number of bytes a pass, no waiting to send), so its watchdog
    stops the motor 0.2 s after the last valid command, and the board answers on."""
    emu, link = board

    def check():
        started(link)
        last = _moving(link, emu, -0.05, 1.0)
        ser = link._serial
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ser.write(b"x\n" * 64)
            ser.read(4096)
        off = _motor_off_after(emu, last)
        assert off is not None and off < WATCHDOG_S + 0.03, off
        assert abs(emu.truth().v_m_s) < 1e-3
        d = link.diagnostics()
        # every line the board read was refused; its replies, four times longer than the
        # lines, did not fit the send buffer and were dropped rather than waited for
        assert d is not None and d.lines_refused > 1000 and d.replies_dropped > 1000, d
        assert emu.resets[-1][1] == "port opened"  # no reset: the sketch kept passing

    real_time(check)


def test_a_hung_sketch_is_reset_by_the_mcu_watchdog(board):
    """The sketch hangs mid-move (interrupts off, spinning in one place) with the PWM on:
    the MCU's watchdog resets the board within its 120 ms, its pins float and the motor
    stops; the host reads the boot line as a reset, and the board says why it reset."""
    emu, link = board
    started(link)
    # the sketch runs with its watchdog on: WDE set, prescaler 120 ms (WDP 0b0011)
    assert emu.watchdog and emu.watchdog[-1][1] & 0x2F == 0x0B, emu.watchdog
    _moving(link, emu, 0.05, 0.5)
    emu.hang()
    hung = emu.truth().t_s
    with pytest.raises(ConveyorResetError):
        drive(link, emu, lambda t: 0.025 + 0.05 * t, 1.0)
    assert emu.resets[-1][1] == "watchdog"
    assert 0.0 < emu.resets[-1][0] - hung < 0.12 + 0.01
    off = _motor_off_after(emu, hung)
    assert off is not None and off < 0.12 + 0.01
    # asked on the same port (a new link's opening would reset the board again)
    fields = link._request("V", lambda f: f[0] == "V")
    assert fields is not None and parse_boot(fields).by_watchdog, fields  # MCUSR's WDRF


def test_a_cut_encoder_mid_move_is_a_following_error(board):
    """The encoder's cable drops while the belt moves at 20 mm/s: the measured position
    stands, the error grows and at 5 mm the board stops the motor and says why."""
    emu, link = board

    def check():
        started(link)
        _moving(link, emu, 0.02, 0.5)
        x_cut = emu.truth().x_m
        emu.cut_encoder()
        cut = emu.truth().t_s
        with pytest.raises(ConveyorFaultError, match="following error") as e:
            drive(link, emu, lambda t: 0.01 + 0.02 * t, 1.5)
        assert e.value.flags & FLAG_FOLLOWING
        off = _motor_off_after(emu, cut)
        assert off is not None and off < 0.5, off
        # how far the belt ran blind, at up to the full supply: a few centimetres at most
        assert abs(emu.truth().x_m - x_cut) < 0.05

    real_time(check)


def test_a_jammed_belt_is_a_stall(board):
    """The belt is blocked, then asked to move 4 mm (less than the following-error
    limit): the output saturates (once the motor's rule has ramped the loop's reference
    far enough), the belt does not move, and 200 ms later the board stops the motor."""
    emu, link = board

    def check():
        started(link)
        drive(link, emu, lambda t: 0.0, 0.2)
        emu.jam()
        jammed = emu.truth().t_s
        with pytest.raises(ConveyorFaultError, match="stall") as e:
            drive(link, emu, lambda t: 0.004, 1.0)
        assert e.value.flags & FLAG_STALL and not e.value.flags & FLAG_FOLLOWING
        # the stall's 200 ms (and the samples' few ms either side)
        span = _saturated_span(emu, jammed)
        assert span is not None and 0.2 < span < 0.2 + 0.1, span

    real_time(check)


def test_encoder_errors_past_the_limit_stop_the_motor_and_are_counted(board):
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.0, 0.2)
    emu.encoder_errors()  # 20 glitches: both lines flipping at once, and back
    with pytest.raises(ConveyorFaultError, match="encoder errors") as e:
        drive(link, emu, lambda t: 0.0, 0.5)
    assert e.value.flags & FLAG_ENCODER
    d = link.diagnostics()
    assert d is not None and d.encoder_errors >= 8
    # latched: a new start refuses it, naming it, until told to clear it
    with pytest.raises(ConveyorFaultError, match="latched fault from before: encoder errors"):
        link.start(0.0, -0.3, 0.4)
    link.clear_faults = True
    started(link)
    assert link.diagnostics().encoder_errors == 0  # C cleared the count


def test_state_lines_at_seven_weeks_of_uptime_and_full_speed(board):
    """The board up for 2**32 ms less 1.5 s, the belt at -100 mm/s: state lines longer
    than the 40 bytes protocol 1 cut them at (a ten-digit uptime, six-digit position and
    speed) arrive whole, the uptime wraps through zero and the host unwraps it; no false
    fault, no reset seen."""
    emu, link = board

    def check():
        link.open()  # the port's opening resets the board: set its clock after
        emu.set_uptime(2**32 - 1500)
        time.sleep(0.05)
        started(link, 0.35)
        drive(link, emu, lambda t: 0.35 - 0.1 * t, 3.0)  # the board's slew: 100 mm/s
        st = link.state
        assert st is not None and st.t_ms > 2**32 and not st.faults
        assert link.stats.garbage == 0 and link.stats.refused == 0, link.log
        assert min(h.v_m_s for h in emu.history) < -0.095
        assert link.stats.longest > 40

    real_time(check)


def test_enable_while_enabled_is_refused(board):
    """``E1`` would reset the reference and the integral mid-move: refused."""
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.01 * t, 0.3)
    link._write("E1")
    fields = link._wait_line(lambda f: f[0] == "E", time.monotonic() + 0.5)
    assert fields == ["E", "STA"]


def test_a_latched_fault_refuses_the_start_until_cleared():
    """A board whose auto-reset is cut keeps its fault between runs: the next start is
    refused, naming the fault; with ``clear_faults`` it starts."""
    with ConveyorEmulator(report_ms=2.0, dtr_reset=False) as emu:
        first = ConveyorLink(emu.port, period_s=DT)
        started(first)
        drive(first, emu, lambda t: 0.0, 0.2)
        time.sleep(0.4)  # silent: the board's watchdog stops it
        with pytest.raises(ConveyorFaultError, match="watchdog"):
            drive(first, emu, lambda t: 0.0, 0.1)
        first.close()
        second = ConveyorLink(emu.port, period_s=DT)
        try:
            with pytest.raises(ConveyorFaultError, match="latched fault from before: watchdog"):
                second.start(0.0, -0.3, 0.4)
        finally:
            second.close()
        third = ConveyorLink(emu.port, period_s=DT, clear_faults=True)
        try:
            started(third)
            drive(third, emu, lambda t: 0.0, 0.3)
            assert third.state.enabled and not third.state.faults
            assert any("cleared" in line and "watchdog" in line for line in third.log)
        finally:
            third.close()
        assert [cause for _, cause in emu.resets] == ["power on"]  # no reset in between


def test_a_firmware_built_for_another_drum_is_refused(board):
    emu, _ = board
    link = ConveyorLink(emu.port, period_s=DT, drum=(0.025, 2400))
    try:
        with pytest.raises(ConveyorError, match="built for a 20000 um drum and 2400 counts"):
            link.open()
    finally:
        link.close()
    good = ConveyorLink(emu.port, period_s=DT, drum=(0.02, 2400))
    try:
        good.open()
    finally:
        good.close()


def test_a_reference_out_of_range_stops_the_run(board):
    emu, link = board
    started(link)
    with pytest.raises(ConveyorFaultError, match="outside its limits"):
        drive(link, emu, lambda t: 0.0 if t < 0.1 else 0.5, 0.5)  # 0.5 m: past 0.4


def test_a_reference_from_someone_else_is_seen(board):
    """Another program writes a reference to the same port: the board's state names a
    reference this link never sent."""
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.0, 0.2)
    link._serial.write(frame(f"R,{(link._seq + 30000) % 65536},0"))
    with pytest.raises(ConveyorFaultError, match="not taking this link's references"):
        drive(link, emu, lambda t: 0.0, 0.3)


def test_a_motor_switched_off_behind_the_links_back_is_seen(board):
    emu, link = board
    started(link)
    drive(link, emu, lambda t: 0.0, 0.2)
    link._serial.write(frame("E0"))
    with pytest.raises(ConveyorFaultError, match="motor is off"):
        drive(link, emu, lambda t: 0.0, 0.3)
    assert not FLAG_WATCHDOG & link.state.flags  # it was not the watchdog


def test_homing_puts_q7_where_the_switch_is_and_moves_the_belt_to_the_start():
    """The switch opens at belt position -30 mm, which is q7 = -0.25 m: the board homes
    on it (off the switch side first: it starts closed), the start at q7 = -0.2 m moves
    the belt 50 mm up from the switch, and the position read is the belt's."""
    with ConveyorEmulator(report_ms=2.0, home_x_m=-0.03) as emu:
        link = ConveyorLink(emu.port, period_s=DT)
        try:
            travel = []
            link.home(-0.25, timeout_s=20.0, progress=travel.append)
            assert link.state.homed and min(travel) < -0.025  # it went down to the switch
            assert link.start(-0.2, -0.3, 0.4) == pytest.approx(-0.2, abs=0.2e-3)
            assert emu.truth().x_m == pytest.approx(-0.03 + 0.05, abs=0.3e-3)
            link.enable()
            drive(link, emu, lambda t: -0.2 + 0.01 * t, 0.5)
            # then held, so that the board's report and the model's truth, read at
            # different instants, are of a belt standing still (moving at 10 mm/s, the
            # two could be 0.2 mm apart from a 20 ms late report alone)
            drive(link, emu, lambda t: -0.2 + 0.005, 0.4)
            x = emu.truth().x_m
            assert link.q7_m() == pytest.approx(-0.25 + (x + 0.03), abs=0.2e-3)
        finally:
            link.close()


def test_the_start_ends_with_the_belt_standing_where_it_was_moved_to():
    """A host that reads the board seldom (a loaded one: every 20 ms here) sees the belt
    pass within 0.2 mm of the start at the move's speed: the move ends only once the belt
    stands there. (Switched off as it passed, at 20 mm/s, it coasted on 0.55-0.64 mm, and
    q7's frame moved with it.)"""
    with ConveyorEmulator(report_ms=2.0, home_x_m=-0.03) as emu:
        link = ConveyorLink(emu.port, period_s=0.02)
        try:
            link.home(-0.25, timeout_s=20.0)
            link.start(-0.2, -0.3, 0.4)
            assert emu.truth().x_m == pytest.approx(-0.03 + 0.05, abs=0.3e-3)
        finally:
            link.close()


@pytest.mark.parametrize("switch", ["none wired", "wire broken"])
def test_a_home_switch_that_never_closes_fails_the_homing(switch):
    """No switch on the input (it rests open at its pull-up) or its wire broken: the board
    reads 'at home' from the start, backs off 30 mm for it to close, and gives up."""
    home = None if switch == "none wired" else -0.03
    with ConveyorEmulator(report_ms=2.0, home_x_m=home) as emu:
        link = ConveyorLink(emu.port, period_s=DT)
        try:
            link.open()
            if switch == "wire broken":
                emu.break_home_wire()
            with pytest.raises(ConveyorFaultError, match="could not home: home switch"):
                link.home(0.0, timeout_s=20.0)
            assert 0.025 < emu.truth().x_m < 0.04  # the 30 mm it backed off, and no more
            time.sleep(0.05)
            assert emu.truth().U_V == 0.0
            with pytest.raises(ConveyorFaultError, match="latched fault from before: home"):
                link.start(0.0, -0.3, 0.4)
        finally:
            link.close()
