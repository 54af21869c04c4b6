"""The conveyor board checked without moving the belt: its port opened, its boot line
(the firmware's name, version and protocol, and the drum and encoder it was built for,
against the cell's drive file), every line's CRC, its state (a fault latched from an
earlier run, homed or not), its counters (encoder errors, lines refused). The motor is
never enabled: the only lines sent are the state and counter requests, and the motor-off
line on closing."""

from __future__ import annotations

from control.errors import TwincellError
from hardware.conveyor import ConveyorLink
from hardware.conveyor_errors import ConveyorError
from hardware.conveyor_protocol import flag_names
from twin.commissioning.verdicts import Verdict, failed, passed
from twin.files.scene import Scene

__all__ = ["check_conveyor"]


def check_conveyor(scene: Scene, uri: str) -> list[Verdict]:
    """The verdicts on the conveyor board at ``uri`` (``serial://DEVICE?baud=N``, a
    device path, or ``emulator``)."""
    from twin.plants.devices import open_scene_conveyor

    try:
        device = open_scene_conveyor(scene, uri)
    except TwincellError as e:
        return [failed("conveyor: address", str(e), "give it as serial:///dev/ttyUSB0")]
    link = device.driver
    try:
        out = _opened(link)
        if out[-1].status == "fail":
            return out
        return out + _state(scene, link)
    finally:
        device.close()


def _opened(link: ConveyorLink) -> list[Verdict]:
    """The port opened and the board's boot line read and checked."""
    try:
        version = link.open()
    except ConveyorError as e:
        text = str(e)
        if "Permission denied" in text:
            todo = (
                "add this user to the serial ports' group (sudo usermod -aG dialout "
                "$USER), then log in again"
            )
        elif "Device or resource busy" in text or "busy" in text:
            todo = "another program has the port open (a serial monitor?): close it"
        elif "built for" in text:
            todo = "build and flash the firmware from the cell's drive file (make firmware)"
        elif "speaks" in text:
            todo = "flash hardware/conveyor_firmware (make firmware, then avrdude)"
        else:
            todo = "check the USB cable and the port (ls /dev/ttyUSB* /dev/ttyACM*)"
        return [failed("conveyor: board", text, todo)]
    b = link.boot
    out = [
        passed("conveyor: board", f"{version} on {link.port}, protocol {b.protocol}"),
    ]
    if link.drum is None:
        out.append(
            Verdict(
                "conveyor: build",
                "warn",
                f"built for a {b.drum_radius_um} um drum and {b.counts_per_rev} counts a turn; "
                "the scene names no drive file to compare",
                "give the scene's [drives] its conveyor drive file",
            )
        )
    else:
        out.append(
            passed(
                "conveyor: build",
                f"a {b.drum_radius_um} um drum and {b.counts_per_rev} counts a turn, as the "
                "cell's drive file",
            )
        )
    return out


def _state(scene: Scene, link: ConveyorLink) -> list[Verdict]:
    """The board's state and counters, asked."""
    try:
        st = link.read_state()
        diag = link.diagnostics()
    except ConveyorError as e:
        return [failed("conveyor: state", str(e), "check the USB cable; power the board again")]
    out = []
    if st.faults:
        names = ", ".join(flag_names(st.faults))
        out.append(
            failed(
                "conveyor: faults",
                f"a fault latched from before: {names}",
                "look at the belt for what stopped it, then run with --clear-faults",
            )
        )
    else:
        out.append(passed("conveyor: faults", "none latched"))
    bad = link.stats.garbage
    out.append(
        passed("conveyor: lines", "every line's CRC and fields good")
        if bad == 0
        else Verdict(
            "conveyor: lines",
            "warn",
            f"{bad} lines with a bad CRC or fields",
            "electrical noise on the USB cable: a shorter or shielded one",
        )
    )
    if diag is None:
        out.append(failed("conveyor: encoder", "the board gave no counters", "flash it again"))
    elif diag.encoder_errors:
        out.append(
            Verdict(
                "conveyor: encoder",
                "warn",
                f"{diag.encoder_errors} encoder errors since the board's reset, at "
                f"{1000 * st.pos_m:+.2f} mm",
                "check the encoder's cable and its shield (both lines flipping at once)",
            )
        )
    else:
        out.append(passed("conveyor: encoder", f"no errors, the belt at {1000 * st.pos_m:+.2f} mm"))
    home = scene.lockstep.belt_home_q7_m if scene.lockstep is not None else None
    if home is None:
        out.append(
            passed(
                "conveyor: zero",
                "no home switch in the scene: the belt's zero is where it stands (the "
                "operator's zero)",
            )
        )
    else:
        out.append(
            passed(
                "conveyor: zero",
                f"the home switch at q7 = {1000 * home:+.1f} mm; the run homes first"
                + (" (the board says it is homed already)" if st.homed else ""),
            )
        )
    return out
