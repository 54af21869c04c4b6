"""The conveyor's line protocol on the PC side: framing, checksums, state lines, URIs."""

import os

import pytest

from hardware.conveyor import ConveyorLink, ConveyorLostError
from hardware.conveyor_protocol import (
    BoardState,
    ProtocolError,
    flag_names,
    frame,
    parse_line,
    parse_state,
)
from hardware.devices import DeviceURIError, parse_melfa_uri, parse_serial_uri


def test_frame_and_parse_round_trip():
    for body in ("V", "S", "E1", "R,65535,-300000", "L,-300000,400000"):
        line = frame(body)
        assert line.endswith(b"\n") and line.count(b"*") == 1
        assert parse_line(line) == body.split(",")


def test_checksum_is_nmea_xor():
    # "S": 0x53
    assert frame("S") == b"S*53\n"
    xor = ord("R") ^ ord(",") ^ ord("1") ^ ord(",") ^ ord("0")
    assert frame("R,1,0") == b"R,1,0*%02X\n" % xor


@pytest.mark.parametrize(
    "line",
    [b"S*54\n", b"S*5\n", b"S53\n", b"*53\n", b"S*ZZ\n", b"R,1,0*00\n", b"\xff*FF\n"],
)
def test_bad_lines_are_refused(line):
    with pytest.raises(ProtocolError):
        parse_line(line)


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
