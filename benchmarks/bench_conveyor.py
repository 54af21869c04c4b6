"""The conveyor link: the real firmware on the emulated board, through the pty and the
driver. First a reference every 7.1 ms for a while (the lockstep's way): whether every
period finds a new state, lines lost or refused; then one reference and
its state line back, waited for, many times (the line's round trip through the emulated
UART at 115200 baud and the firmware); against a bare round trip of a line through a pty
(a Python echo on the other side) measured in the same run.

Run: .venv/bin/python benchmarks/bench_conveyor.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hardware.conveyor import ConveyorLink  # noqa: E402
from hardware.conveyor_emulator import ConveyorEmulator  # noqa: E402

DT = 0.0071


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def _bare_pty_round_trip(n: int = 2000) -> list[float]:
    """A 20-byte line written to a pty and echoed back by a thread on its master [s]."""
    import serial

    master, slave = os.openpty()
    stop = threading.Event()

    def echo() -> None:
        while not stop.is_set():
            try:
                data = os.read(master, 256)
            except OSError:
                return
            os.write(master, data)

    th = threading.Thread(target=echo, daemon=True)
    th.start()
    port = serial.Serial(os.ttyname(slave), 115200, timeout=1.0)
    line = b"R,12345,-123456*5A\n"
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        port.write(line)
        port.read_until(b"\n")
        times.append(time.perf_counter() - t0)
    stop.set()
    port.close()
    os.close(slave)
    os.close(master)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    emu = ConveyorEmulator(report_ms=50.0).start()
    link = ConveyorLink(emu.port, period_s=DT)
    link.start(0.0, -0.3, 0.4)
    link.enable()
    fresh = 0  # periods that found a state newer than the last period's
    last = None
    n = round(args.seconds / DT)
    t0 = time.monotonic()
    for k in range(n):
        t = k * DT
        ref = 0.0125 * (t % 4.0) if (t // 4.0) % 2 == 0 else 0.0125 * (4.0 - t % 4.0)
        st = link.command(ref)
        if st is not None and st != last:
            fresh += 1
        last = st
        pause = t0 + (k + 1) * DT - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    stats = link.stats
    streamed_sent, streamed_states = stats.sent, stats.states
    # one reference and its state, waited for
    trips = []
    for k in range(300):
        t1 = time.perf_counter()
        fields = link._request(f"R,{k},0", lambda f, k=k: f[0] == "S" and f[1] == str(k), tries=1)
        if fields is not None:
            trips.append(time.perf_counter() - t1)
    link.close()
    emu.close()
    bare = _bare_pty_round_trip()
    trip_ms = [v * 1000 for v in trips]
    bare_ms = [v * 1000 for v in bare]
    print(f"{n} periods of {DT * 1000:.1f} ms against the emulated board ({args.seconds:.0f} s)")
    print(
        f"periods that found a new state: {fresh} of {n}; {streamed_states} states for "
        f"{streamed_sent} lines sent (with the set-up's)"
    )
    print(
        f"reference to its state line, waited for: median {statistics.median(trip_ms):.2f} ms, "
        f"p99 {_pct(trip_ms, 0.99):.2f} ms ({len(trips)} of 300)"
    )
    print(f"lines refused {stats.refused}, garbage {stats.garbage}")
    print(
        f"bare pty round trip of one line (echo): median {statistics.median(bare_ms):.3f} ms, "
        f"p99 {_pct(bare_ms, 0.99):.3f} ms"
    )
    ratio = statistics.median(trip_ms) / statistics.median(bare_ms)
    print(f"ratio board round trip / bare pty round trip: {ratio:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
