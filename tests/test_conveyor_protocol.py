"""The conveyor's line protocol on the PC side: framing, checksums, state lines, URIs."""

import os

import pytest

from hardware.conveyor import ConveyorLink, ConveyorLostError
from hardware.conveyor_protocol import (
    BoardState,
    ProtocolError,
    crc8,
    flag_names,
    frame,
    parse_boot,
    parse_line,
    parse_state,
)
from hardware.devices import DeviceURIError, parse_melfa_uri, parse_serial_uri


def test_frame_and_parse_round_trip():
    for body in ("V", "S", "E1", "R,65535,-300000", "L,-300000,400000"):
        line = frame(body)
        assert line.endswith(b"\n") and line.count(b"*") == 1
        assert parse_line(line) == body.split(",")


def test_the_check_is_crc8():
    assert crc8(b"123456789") == 0xF4  # CRC-8 (polynomial 0x07, from 0): its check value
    assert frame("S") == b"S*%02X\n" % crc8(b"S")


def test_what_an_xor_checksum_missed_is_caught():
    """Two equal bytes lost (an XOR of the body cancels them) and two bytes swapped."""
    good = frame("R,7,300000")
    lost = good.replace(b"300000", b"3000")  # the CRC of the longer line, kept
    swapped = good.replace(b"R,7,", b"R,,7")
    for bad in (lost, swapped):
        with pytest.raises(ProtocolError, match="CRC"):
            parse_line(bad)


@pytest.mark.parametrize(
    "line",
    [b"S*BF\n", b"S*B\n", b"SBE\n", b"*BE\n", b"S*ZZ\n", b"R,1,0*00\n", b"\xff*FF\n"],
)
def test_bad_lines_are_refused(line):
    with pytest.raises(ProtocolError):
        parse_line(line)


def test_a_byte_outside_printable_ascii_is_refused():
    body = b"R,1,\x000"
    with pytest.raises(ProtocolError, match="printable"):
        parse_line(b"%s*%02X\n" % (body, crc8(body)))
    with pytest.raises(ValueError):
        frame("R,1,\t0")


def test_boot_line_names_the_drum_and_the_reset_cause():
    body = b"B,twincell-conveyor,2.0.0,2,20000,2400,8"  # longer than the host may send
    boot = parse_boot(parse_line(b"%s*%02X\n" % (body, crc8(body))))
    assert (boot.protocol, boot.drum_radius_um, boot.counts_per_rev) == (2, 20000, 2400)
    assert boot.by_watchdog
    old = parse_boot(["V", "twincell-conveyor", "1.0.0", "1"])  # protocol 1's: named
    assert old.protocol == 1 and old.counts_per_rev == 0
    with pytest.raises(ProtocolError):
        parse_boot(["B", "x", "1", "2", "3"])


def test_one_flipped_bit_is_caught():
    line = frame("R,12,123456")
    for k in range(len(line) - 1):  # every byte but the newline
        for bit in range(7):
            bad = bytearray(line)
            bad[k] ^= 1 << bit
            if bad[k] == ord("\n"):
                continue
            with pytest.raises(ProtocolError):
                parse_line(bytes(bad))


def test_state_line_in_metres():
    st = parse_state(parse_line(frame("S,7,1234,-52360,12500,-977,33")))
    assert st == BoardState(7, 1234, -0.05236, 0.0125, -0.977, 33)
    assert st.enabled and not st.faults
    assert flag_names(st.flags) == ["enabled", "saturated"]
    with pytest.raises(ProtocolError):
        parse_state(["S", "1", "2"])
    with pytest.raises(ProtocolError):
        parse_state(["S", "1", "2", "x", "4", "5", "6"])


def test_frame_refuses_what_cannot_be_a_body():
    with pytest.raises(ValueError):
        frame("R,1*2")
    with pytest.raises(ValueError):
        frame("R," + "9" * 40)


def test_serial_uri():
    assert parse_serial_uri("serial:///dev/ttyUSB0?baud=57600") == ("/dev/ttyUSB0", 57600)
    assert parse_serial_uri("serial:///dev/ttyACM1") == ("/dev/ttyACM1", 115200)
    assert parse_serial_uri("/dev/ttyUSB3") == ("/dev/ttyUSB3", 115200)
    for bad in ("tcp://x", "serial:///dev/ttyUSB0?baud=fast", "serial:///dev/x?speed=9600"):
        with pytest.raises(DeviceURIError):
            parse_serial_uri(bad)


def test_melfa_uri():
    assert parse_melfa_uri("melfa://192.168.0.20:10000") == ("192.168.0.20", 10000)
    assert parse_melfa_uri("melfa://127.0.0.1") == ("127.0.0.1", 10000)
    for bad in ("melfa://", "udp://1.2.3.4:10000", "melfa://host:port", "melfa://h:1/x"):
        with pytest.raises(DeviceURIError, match="expected melfa://HOST:PORT"):
            parse_melfa_uri(bad)


def test_silent_port_is_reported_not_waited_on_forever():
    """A pty with nothing behind it: the link gives up with a message that says why."""
    master, slave = os.openpty()
    try:
        link = ConveyorLink(os.ttyname(slave), ready_timeout_s=0.3)
        with pytest.raises(ConveyorLostError, match="no conveyor board answers"):
            link.open()
        link.close()
    finally:
        os.close(master)
        os.close(slave)
