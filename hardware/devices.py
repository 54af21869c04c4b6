"""The device registry: a robot or a conveyor board named by a URI, opened with what its
kind needs, so nobody builds a driver by hand.

Robots: ``melfa://HOST:PORT`` (a CR750-D in real-time external control; the port
defaults to 10000) or ``emulator`` (:class:`MelfaEmulator` started on 127.0.0.1).
Conveyors: ``serial:///dev/ttyUSB0?baud=115200`` (or a bare device path) or ``emulator``
(the firmware on an emulated board). Every device comes back as a :class:`Device`: the
driver, and the emulator it owns when there is one, closed together.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar
from urllib.parse import parse_qs, urlparse

from control.errors import TwincellError
from hardware.conveyor import ConveyorLink
from hardware.conveyor_emulator import BeltModel, ConveyorEmulator
from hardware.melfa import MelfaLink
from hardware.melfa_emulator import MelfaEmulator

__all__ = [
    "DEFAULT_BAUD",
    "DEFAULT_MELFA_PORT",
    "Device",
    "DeviceOpenError",
    "DeviceURIError",
    "RobotEmulation",
    "open_conveyor",
    "open_robot",
    "parse_melfa_uri",
    "parse_serial_uri",
]

DEFAULT_MELFA_PORT = 10000
DEFAULT_BAUD = 115200
EMULATOR = "emulator"

D = TypeVar("D")


class DeviceURIError(TwincellError):
    """A device URI that names no device this registry knows."""


class DeviceOpenError(TwincellError):
    """A device URI that parses but whose device cannot be resolved or opened."""


@dataclass
class Device(Generic[D]):
    """An open device.

    Attributes:
        uri: What it was opened as.
        driver: The link (:class:`MelfaLink`, :class:`ConveyorLink`).
        emulator: The emulator behind it, owned by this device (None for real hardware).
    """

    uri: str
    driver: D
    emulator: MelfaEmulator | ConveyorEmulator | None = None

    @property
    def emulated(self) -> bool:
        return self.emulator is not None

    def close(self) -> None:
        """Close the driver, then its emulator."""
        try:
            self.driver.close()
        finally:
            if self.emulator is not None:
                self.emulator.close()


@dataclass(frozen=True)
class RobotEmulation:
    """What an emulated controller needs of the robot (controller joints, [rad])."""

    J_start_rad: Sequence[float]
    J_min_rad: Sequence[float]
    J_max_rad: Sequence[float]
    qd_max_rad_s: Sequence[float]


def parse_melfa_uri(uri: str) -> tuple[str, int]:
    """``melfa://HOST:PORT`` (the port defaults to 10000) to (host, port)."""
    u = urlparse(uri)
    try:
        port = u.port
    except ValueError:
        port = -1
    if u.scheme != "melfa" or not u.hostname or port == -1 or u.path not in ("", "/"):
        raise DeviceURIError(f"--robot: expected melfa://HOST:PORT or {EMULATOR}, got {uri!r}")
    return u.hostname, port if port is not None else DEFAULT_MELFA_PORT


def parse_serial_uri(uri: str) -> tuple[str, int]:
    """``serial:///dev/ttyUSB0?baud=115200`` (or a bare device path) to (port, baud)."""
    if uri.startswith("/"):
        return uri, DEFAULT_BAUD
    u = urlparse(uri)
    if u.scheme != "serial":
        raise DeviceURIError(
            f"--conveyor: expected serial:///dev/ttyUSB0?baud={DEFAULT_BAUD}, a device path "
            f"or {EMULATOR}, got {uri!r}"
        )
    query = parse_qs(u.query)
    if set(query) - {"baud"} or not u.path or u.netloc:
        raise DeviceURIError(f"--conveyor: {uri!r}: expected serial://DEVICE?baud=N")
    try:
        baud = int(query.get("baud", [str(DEFAULT_BAUD)])[0])
    except ValueError:
        raise DeviceURIError(f"--conveyor: {uri!r}: baud must be an integer") from None
    return u.path, baud


def open_robot(
    uri: str, period_s: float, emulation: RobotEmulation | None = None
) -> Device[MelfaLink]:
    """The robot named by ``uri``, its link open (real-time control not yet started).

    Args:
        uri: ``melfa://HOST:PORT`` or ``emulator``.
        period_s: The controller's period [s].
        emulation: For ``emulator``: the robot it emulates (required there).
    """
    if uri == EMULATOR:
        if emulation is None:
            raise DeviceURIError("--robot emulator: this robot has no controller to emulate")
        e = emulation
        emu = MelfaEmulator(
            e.J_start_rad, e.J_min_rad, e.J_max_rad, e.qd_max_rad_s, period_s=period_s
        ).start()
        try:
            return Device(uri, MelfaLink(*emu.address, period_s=period_s), emu)
        except BaseException:
            emu.close()
            raise
    host, port = parse_melfa_uri(uri)
    try:
        link = MelfaLink(host, port, period_s=period_s)
    except OSError as e:  # socket.gaierror: no such host; or no socket to be had
        raise DeviceOpenError(
            f"--robot {uri}: cannot reach the controller at {host}:{port} ({e}); give "
            "its address as melfa://HOST:PORT (the factory address is 192.168.0.20:10000)"
        ) from e
    return Device(uri, link)


def open_conveyor(
    uri: str,
    period_s: float,
    belt: BeltModel | None = None,
    drum: tuple[float, int] | None = None,
    clear_faults: bool = False,
    emulated_home_x_m: float | None = None,
    reversal_min_s: float = 0.0,
) -> Device[ConveyorLink]:
    """The conveyor board named by ``uri``, its port not yet opened (see
    :meth:`ConveyorLink.start`).

    Args:
        uri: ``serial://DEVICE?baud=N``, a device path, or ``emulator``.
        period_s: The period at which the board will be commanded [s].
        belt: For ``emulator``: the drive it emulates (required there).
        drum, clear_faults, reversal_min_s: See :class:`ConveyorLink`.
        emulated_home_x_m: For ``emulator``: its home switch (see
            :class:`ConveyorEmulator`); None: none wired.
    """
    checks = {"drum": drum, "clear_faults": clear_faults, "reversal_min_s": reversal_min_s}
    if uri == EMULATOR:
        if belt is None:
            raise DeviceURIError("--conveyor emulator: no belt drive to emulate")
        emu = ConveyorEmulator(belt, speed=1.0, report_ms=50.0, home_x_m=emulated_home_x_m)
        emu.start()
        try:
            return Device(uri, ConveyorLink(emu.port, period_s=period_s, **checks), emu)
        except BaseException:
            emu.close()
            raise
    device, baud = parse_serial_uri(uri)
    return Device(uri, ConveyorLink(device, baud, period_s=period_s, **checks))
