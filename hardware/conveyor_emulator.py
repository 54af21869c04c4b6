"""The conveyor board without the hardware: the real firmware image on an emulated
ATmega328P (``conveyor_sim``, built on simavr), with a model of the driver, motor, belt
and encoder on its pins, and its UART behind a pty that :class:`ConveyorLink` opens
like the Nano's USB port.

The firmware and the emulator are built by ``make firmware conveyor-sim`` (with the
Debian packages of ``tools/system-packages.txt``);
:func:`ensure_built` runs it when the programs are missing or older than their sources.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from hardware.conveyor import ConveyorError
from hardware.conveyor_drive import DEFAULT_DRIVE_FILE, ConveyorDrive, load_conveyor_drive
from hardware.realtime import EMULATOR_PRIORITY, HELPER_PRIORITY, make_process_realtime

__all__ = ["BeltModel", "BeltTruth", "ConveyorEmulator", "ensure_built"]

_ROOT = Path(__file__).resolve().parent.parent
BUILD = _ROOT / "build" / "firmware"
FIRMWARE_ELF = BUILD / "conveyor_firmware.elf"
SIM = BUILD / "conveyor_sim"
_SOURCES = [
    _ROOT / "hardware" / "conveyor_firmware" / "conveyor_firmware.ino",
    _ROOT / "hardware" / "conveyor_firmware" / "config.h",
    _ROOT / "hardware" / "conveyor_sim" / "conveyor_sim.c",
    DEFAULT_DRIVE_FILE,  # the firmware's drive.h is made from it
]


def _symbol(name: str, elf: Path = FIRMWARE_ELF) -> int | None:
    """The address binutils-avr's ``avr-nm`` gives ``name`` in ``elf`` (None when the tool
    or the symbol is missing): a byte address in flash, or 0x800000 + the data address."""
    nm = shutil.which("avr-nm")
    if nm is None:
        return None
    out = subprocess.run([nm, str(elf)], capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    return None


def millis_address(elf: Path = FIRMWARE_ELF) -> int | None:
    """The data-space address of the Arduino core's ``timer0_millis`` in ``elf``."""
    addr = _symbol("timer0_millis", elf)
    return None if addr is None else addr - 0x800000


def ensure_built() -> None:
    """Builds the firmware and the emulator when missing or out of date."""
    newest = max(p.stat().st_mtime for p in _SOURCES)
    if all(p.exists() and p.stat().st_mtime >= newest for p in (FIRMWARE_ELF, SIM)):
        return
    r = subprocess.run(
        ["make", "-s", "-C", str(_ROOT), "firmware", "conveyor-sim"],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise ConveyorError(
            f"building the conveyor firmware and its emulator failed:\n{r.stdout}{r.stderr}\n"
            "They need the Debian packages of tools/system-packages.txt (make test "
            "installs them: tools/system-packages)"
        )


@dataclass(frozen=True)
class BeltModel:
    """The emulated drive: MD30B, gear motor, belt drum, belt and part.

    Attributes:
        R_ohm, L_H: Armature resistance [Ohm] and inductance [H].
        K_M_Nm_A, K_w_Vs_rad: Torque and back-EMF constants of the motor.
        J_E_kg_m2: Rotor inertia [kg m^2] (seen at the belt as J_E n^2 / r^2).
        gear_ratio: Gearbox ratio n.
        radius_m: Drum radius [m].
        mass_kg: Belt and part [kg].
        viscous_N_s_m, coulomb_N: Friction at the belt.
        supply_V: The driver's supply [V] (the firmware scales its PWM by its own).
        counts_per_rev: Encoder counts per drum turn.
    """

    R_ohm: float
    L_H: float
    K_M_Nm_A: float
    K_w_Vs_rad: float
    J_E_kg_m2: float
    gear_ratio: float
    radius_m: float
    viscous_N_s_m: float
    coulomb_N: float
    supply_V: float
    counts_per_rev: int
    mass_kg: float = 5.0

    @classmethod
    def from_drive(cls, drive: ConveyorDrive, mass_kg: float = 5.0, **changes: float) -> BeltModel:
        """The belt driven by ``drive`` (its motor, drum, friction and supply), moving
        ``mass_kg`` (belt and part), with ``changes`` to any field."""
        fields = {
            "R_ohm": drive.R_ohm,
            "L_H": drive.L_H,
            "K_M_Nm_A": drive.K_M_Nm_A,
            "K_w_Vs_rad": drive.K_w_Vs_rad,
            "J_E_kg_m2": drive.J_E_kg_m2,
            "gear_ratio": drive.gear_ratio,
            "radius_m": drive.drum_radius_m,
            "viscous_N_s_m": drive.viscous_N_s_m,
            "coulomb_N": drive.coulomb_N,
            "supply_V": drive.supply_V,
            "counts_per_rev": drive.counts_per_rev,
            "mass_kg": mass_kg,
        }
        return cls(**{**fields, **changes})

    def args(self) -> list[str]:
        pairs = [
            ("--R", self.R_ohm),
            ("--L", self.L_H),
            ("--KM", self.K_M_Nm_A),
            ("--Kw", self.K_w_Vs_rad),
            ("--JE", self.J_E_kg_m2),
            ("--gear", self.gear_ratio),
            ("--radius", self.radius_m),
            ("--mass", self.mass_kg),
            ("--viscous", self.viscous_N_s_m),
            ("--coulomb", self.coulomb_N),
            ("--supply", self.supply_V),
            ("--counts", self.counts_per_rev),
        ]
        return [s for k, v in pairs for s in (k, repr(float(v)))]


class BeltTruth(NamedTuple):
    """The emulated belt as the model has it (not as the firmware measures it)."""

    t_s: float  # emulated time since power-on [s]
    x_m: float  # belt position [m]
    v_m_s: float  # belt speed [m/s]
    U_V: float  # the driver's output voltage [V]
    i_A: float  # motor current [A]
    counts: int  # the count the encoder's pins show


class ConveyorEmulator:
    """The emulated conveyor board as a child process.

    Args:
        belt: The model of the drive (default: the rv2fb cells' conveyor,
            ``scenes/drives/conveyor_belt.toml``).
        speed: Emulated seconds per wall second (1: real time, as lockstep needs; 0: as
            fast as the machine runs).
        x0_m: Where the belt stands at power-on [m].
        report_ms: How often the model's truth is reported [ms of emulated time].
        realtime: Run the emulator under SCHED_FIFO where the OS permits (the board has
            its own MCU; a busy PC must not slow the emulated one).
        dtr_reset: Opening the port resets the board, as a Nano's DTR line does; False:
            a board whose auto-reset is cut keeps its state (and its faults) between runs.
        home_x_m: Where the axis's home switch opens (at or below this belt position
            [m]); None: no switch wired (the input rests open, at its pull-up).
        firmware: The sketch's ELF (default: the one ``make firmware`` builds).
    """

    def __init__(
        self,
        belt: BeltModel | None = None,
        speed: float = 1.0,
        x0_m: float = 0.0,
        report_ms: float = 5.0,
        realtime: bool = True,
        dtr_reset: bool = True,
        home_x_m: float | None = None,
        firmware: Path = FIRMWARE_ELF,
    ) -> None:
        self.home_x_m = home_x_m
        self.firmware = Path(firmware)
        self.realtime = realtime
        self.dtr_reset = dtr_reset
        self.belt = belt or BeltModel.from_drive(load_conveyor_drive())
        self.speed = speed
        self.x0_m = x0_m
        self.report_ms = report_ms
        self.port: str | None = None
        self.resets: list[tuple[float, str]] = []
        self.watchdog: list[tuple[float, int]] = []  # (emulated time, WDTCSR) at each change
        self.history: list[BeltTruth] = []
        self._done = threading.Condition()
        self._done_lines: list[str] = []
        self._truth: BeltTruth | None = None
        self._proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self._pty_ready = threading.Event()
        self._lock = threading.Lock()

    def start(self) -> ConveyorEmulator:
        """Builds (if needed), starts the emulator and waits for its pty."""
        ensure_built()
        cmd = [
            str(SIM),
            str(self.firmware),
            "--speed",
            repr(float(self.speed)),
            "--x0",
            repr(float(self.x0_m)),
            "--report-ms",
            repr(float(self.report_ms)),
            *self.belt.args(),
        ]
        addr = millis_address(self.firmware)
        if addr is not None:
            cmd += ["--millis-addr", str(addr)]
        if not self.dtr_reset:
            cmd.append("--no-dtr-reset")
        if self.home_x_m is not None:
            cmd += ["--home-x", repr(float(self.home_x_m))]
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
            # (a device, not part of the run: the terminal's Ctrl-C, sent to the run's
            # process group, is the run's to act on; the board is stopped by the run)
            start_new_session=True,
        )
        if self.realtime:
            make_process_realtime(self._proc.pid, EMULATOR_PRIORITY)
        self._reader = threading.Thread(target=self._read, name="conveyor_sim", daemon=True)
        self._reader.start()
        if not self._pty_ready.wait(10.0):
            err = self._stop_process()
            raise ConveyorError(f"the conveyor emulator did not start: {err}")
        return self

    @property
    def pid(self) -> int | None:
        """The emulator's process id while it runs (its CPU time, its scheduling)."""
        return None if self._proc is None else self._proc.pid

    def truth(self) -> BeltTruth | None:
        """The newest report of the model."""
        with self._lock:
            return self._truth

    def reset_board(self) -> None:
        """Resets the emulated MCU, as a brown-out or a watchdog would mid-run."""
        if self._proc is not None:
            self._proc.send_signal(signal.SIGUSR1)

    def encoder_errors(self) -> None:
        """A burst of encoder errors (both lines flipping at once, as cable noise makes
        them; the count the pins show is unchanged)."""
        if self._proc is not None:
            self._proc.send_signal(signal.SIGUSR2)

    def cut_encoder(self, cut: bool = True) -> None:
        """The encoder's cable drops (both lines rest at the pull-ups, no edges), or is
        plugged back (``cut`` False)."""
        self._command("encoder off" if cut else "encoder on")

    def jam(self, blocked: bool = True) -> None:
        """The belt is blocked (it stands whatever the motor does), or freed."""
        self._command("jam on" if blocked else "jam off")

    def break_home_wire(self, broken: bool = True) -> None:
        """The home switch's wire breaks (the input reads open), or is mended."""
        self._command("home_wire off" if broken else "home_wire on")

    def set_uptime(self, ms: int) -> None:
        """Sets the board's ``millis()`` to ``ms``, as if it had been up that long (its
        next reset starts it from zero again)."""
        if millis_address() is None:
            raise ConveyorError("the firmware's timer0_millis is not found (avr-nm missing?)")
        self._command(f"uptime {int(ms)}")

    def hang(self) -> None:
        """The sketch hangs (interrupts off, spinning in one place; the PWM runs on as it
        was): only the MCU's watchdog can stop the motor now."""
        addr = _symbol("__stop_program")
        if addr is None:
            raise ConveyorError("the firmware's __stop_program is not found (avr-nm missing?)")
        self._command(f"hang {addr}")

    def _command(self, line: str, timeout_s: float = 2.0) -> None:
        """Sends a command to the emulator and waits until it took it."""
        if self._proc is None or self._proc.stdin is None:
            raise ConveyorError("the conveyor emulator is not running")
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()
        with self._done:
            if not self._done.wait_for(lambda: line in self._done_lines, timeout_s):
                raise ConveyorError(f"the conveyor emulator did not take {line!r}")
            self._done_lines.remove(line)

    def unplug(self) -> None:
        """The board disappears: the emulator ends and its pty with it."""
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait(5.0)
            if self._reader is not None:
                self._reader.join(5.0)

    def close(self) -> None:
        self._stop_process()

    def __enter__(self) -> ConveyorEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _stop_process(self) -> str:
        if self._proc is None:
            return ""
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(5.0)
        if self._reader is not None:
            self._reader.join(5.0)  # it ends at the pipe's end
        err = self._proc.stderr.read() if self._proc.stderr else ""
        for pipe in (self._proc.stdin, self._proc.stdout, self._proc.stderr):
            if pipe is not None:
                pipe.close()
        self._proc = None
        return err.strip()

    def _read(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        if self.realtime:
            # This thread shares the interpreter with a lockstep loop: preempted while it
            # holds the GIL, it would stall the loop and the robot emulator's replies (a
            # helper's priority: above the board's own process, see HELPER_PRIORITY).
            make_process_realtime(0, HELPER_PRIORITY)
        for line in self._proc.stdout:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "M" and len(parts) == 7:
                t, x, v, u, i = (float(s) for s in parts[1:6])
                tr = BeltTruth(t, x, v, u, i, int(parts[6]))
                with self._lock:
                    self._truth = tr
                    self.history.append(tr)
            elif parts[0] == "PTY" and len(parts) == 2:
                self.port = parts[1]
                self._pty_ready.set()
            elif parts[0] == "RESET" and len(parts) >= 3:
                self.resets.append((float(parts[1]), " ".join(parts[2:])))
            elif parts[0] == "WDT" and len(parts) == 3:
                self.watchdog.append((float(parts[1]), int(parts[2])))
            elif parts[0] == "DONE":
                with self._done:
                    self._done_lines.append(line[5:].rstrip("\n"))
                    self._done.notify_all()
