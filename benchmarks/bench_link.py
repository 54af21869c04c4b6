"""Loop timing of the robot link: the PC side exchanging one MXT packet per 7.1 ms period
with the controller emulator on 127.0.0.1 (which counts as Mitsubishi's manual says: its
own CCount, TCount for its cycles without a command), the period held by the monotonic
clock under SCHED_FIFO as the lockstep's; the jitter of the periods, the missed ones and
the controller's missed cycles. The peer, in the same run: a bare UDP round trip of the
same 196 bytes to an echo socket. ``--load`` runs two busy processes (one per core, plain
priority) meanwhile.

Run: .venv/bin/python benchmarks/bench_link.py [--seconds 60] [--load] [--no-realtime]
"""

from __future__ import annotations

import argparse
import math
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hardware.clock import PeriodClock  # noqa: E402
from hardware.melfa import MelfaLink  # noqa: E402
from hardware.melfa_emulator import MelfaEmulator  # noqa: E402
from hardware.mxt import PACKET_SIZE  # noqa: E402
from hardware.realtime import realtime_section  # noqa: E402

PERIOD_S = 0.0071
J0 = [0.1, 0.2, 1.0, 0.0, 0.5, 0.0]


def _echo_round_trip_us(n: int) -> float:
    server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    server.bind(("127.0.0.1", 0))
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.05)
        while not stop.is_set():
            try:
                data, peer = server.recvfrom(2048)
            except TimeoutError:
                continue
            server.sendto(data, peer)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(1.0)
    payload = bytes(PACKET_SIZE)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        client.sendto(payload, server.getsockname())
        client.recvfrom(2048)
        times.append(time.perf_counter() - t0)
    stop.set()
    thread.join()
    client.close()
    server.close()
    return statistics.median(times) * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="how long (60)")
    parser.add_argument("--load", action="store_true", help="two busy processes meanwhile")
    parser.add_argument("--no-realtime", action="store_true", help="plain scheduling")
    args = parser.parse_args()
    load = []
    if args.load:
        busy = [sys.executable, "-c", "while True: pass"]
        load = [subprocess.Popen(busy) for _ in range(2)]
    try:
        return _run(args)
    finally:
        for p in load:
            p.kill()
            p.wait()


def _run(args: argparse.Namespace) -> int:
    lo = [math.radians(v) for v in (-240, -120, 0, -200, -120, -360)]
    hi = [math.radians(v) for v in (240, 120, 160, 200, 120, 360)]
    speeds = [math.radians(v) for v in (300, 150, 300, 450, 450, 720)]
    n = int(args.seconds / PERIOD_S)
    exchange = []
    with (
        MelfaEmulator(J0, lo, hi, speeds) as emu,
        MelfaLink(*emu.address) as link,
        realtime_section() if not args.no_realtime else _nothing() as rt,
    ):
        link.start()
        clock = PeriodClock(PERIOD_S)
        clock.start()
        for k in range(n):
            J = [J0[0] + 0.2 * math.sin(2 * math.pi * 0.2 * k * PERIOD_S), *J0[1:]]
            clock.wait()  # on the tick, as the lockstep sends
            t0 = time.perf_counter()
            link.move(J)
            exchange.append(time.perf_counter() - t0)
        stats = link.stats
        ccount0 = emu.ccount_start
        fifo = bool(rt and rt.fifo)
    periods = np.diff(clock.starts) * 1000.0
    jitter = np.abs(periods - PERIOD_S * 1000.0)
    echo = _echo_round_trip_us(2000)
    med_ex = statistics.median(exchange) * 1e6
    print(
        f"{n} periods of {PERIOD_S * 1000:.1f} ms ({args.seconds:.0f} s) against the emulator"
        f" (its CCount from {ccount0}); SCHED_FIFO {fifo}; two busy processes {args.load}"
    )
    p99 = np.percentile(jitter, 99)
    print(
        f"period jitter: median {np.median(jitter):.3f} ms, p99 {p99:.3f} ms, "
        f"max {jitter.max():.3f} ms; late cycles {len(clock.late)}, missed periods {clock.missed}"
    )
    print(
        f"link: sent {stats.sent}, received {stats.received}, lost {stats.lost}, late "
        f"{stats.late}; the controller's missed cycles (TCount) {stats.controller_misses}"
    )
    print(f"one exchange (encode, send, wait, decode): median {med_ex:.0f} us")
    print(f"bare UDP round trip of {PACKET_SIZE} bytes: median {echo:.0f} us")
    print(f"ratio exchange / bare round trip: {med_ex / echo:.1f}x")
    return 0


class _nothing:  # noqa: N801 (a context manager that does nothing)
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


if __name__ == "__main__":
    sys.exit(main())
