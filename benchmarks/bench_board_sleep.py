"""What the emulated conveyor board costs the machine it runs on: the CPU time of the
emulator (simavr running the firmware, and the belt's model) per wall second, with the
link commanding it every 7.1 ms as the lockstep does, the belt standing and then on a
ramp. The firmware as shipped (idle sleep between its millisecond ticks) against the
same firmware built busy-looping (``-DTWINCELL_BUSY_LOOP``, the Arduino way), measured in
the same run, alternately, several times.

Run: .venv/bin/python benchmarks/bench_board_sleep.py [--seconds 4] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hardware.clock import PeriodClock  # noqa: E402
from hardware.conveyor import ConveyorLink  # noqa: E402
from hardware.conveyor_emulator import BUILD, FIRMWARE_ELF, ConveyorEmulator  # noqa: E402
from hardware.realtime import realtime_section  # noqa: E402

DT = 0.0071
BUSY_BUILD = BUILD.parent / "firmware-busy"


def _busy_firmware() -> Path:
    """The shipped sketch built with ``-DTWINCELL_BUSY_LOOP`` (no sleep), into its own
    folder."""
    subprocess.run(
        [
            "make", "-s", "-C", str(ROOT / "hardware" / "conveyor_firmware"),
            f"BUILD={BUSY_BUILD}", "EXTRA_DEFS=-DTWINCELL_BUSY_LOOP", f"PYTHON={sys.executable}",
        ],
        check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    return BUSY_BUILD / "conveyor_firmware.elf"


def _cpu_s(pid: int) -> float:
    """The process's user + system CPU time so far [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _phase(link: ConveyorLink, pid: int, ref_of_t, seconds: float) -> float:
    """The emulator's CPU seconds per wall second while the link sends ``ref_of_t(t)``
    every period."""
    clock = PeriodClock(DT)
    cpu0, wall0 = _cpu_s(pid), time.monotonic()
    clock.start()
    for k in range(round(seconds / DT)):
        link.command(ref_of_t(k * DT))
        clock.wait()
    return (_cpu_s(pid) - cpu0) / (time.monotonic() - wall0)


def _measure(firmware: Path, seconds: float) -> tuple[float, float]:
    """(standing, on a ramp): the emulator's share of a core."""
    emu = ConveyorEmulator(firmware=firmware, report_ms=20.0).start()
    link = ConveyorLink(emu.port, period_s=DT)
    try:
        link.open()
        link.start(0.0, -0.3, 0.4)
        link.enable()
        with realtime_section(lock_memory=False):
            standing = _phase(link, emu.pid, lambda t: 0.0, seconds)
            ramp = _phase(link, emu.pid, lambda t: 0.0125 * t, seconds)  # v7
    finally:
        link.close()
        emu.close()
    return standing, ramp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="each phase's length [s]")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    busy = _busy_firmware()
    runs: dict[str, list[tuple[float, float]]] = {"sleep": [], "busy": []}
    for _ in range(args.repeats):
        runs["sleep"].append(_measure(FIRMWARE_ELF, args.seconds))
        runs["busy"].append(_measure(busy, args.seconds))
    med = {
        k: (statistics.median(s for s, _ in v), statistics.median(r for _, r in v))
        for k, v in runs.items()
    }
    print(f"the emulated board's share of a core, median of {args.repeats} x {args.seconds} s:")
    print(f"  {'':28s} {'belt standing':>14s} {'belt at 12.5 mm/s':>18s}")
    for k, label in (
        ("sleep", "firmware as shipped (sleeps)"),
        ("busy", "busy-looping (yardstick)"),
    ):
        s, r = med[k]
        print(f"  {label:28s} {s:14.3f} {r:18.3f}")
    print(
        f"  busy / shipped: {med['busy'][0] / med['sleep'][0]:.1f}x standing, "
        f"{med['busy'][1] / med['sleep'][1]:.1f}x on the ramp"
    )


if __name__ == "__main__":
    main()
