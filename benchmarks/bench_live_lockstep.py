"""The live view's cost to a synchronized run: the default job in lockstep with both
emulated devices (the README's synchronized run), once with --live and a Foxglove
WebSocket client subscribed to every channel for the whole run, once without, alternated;
per run the periods the controller missed, the late cycles, the work per period and the
time the hypervisor stole meanwhile (the yardstick: a miss while it steals is not ours).

Run: .venv/bin/python benchmarks/bench_live_lockstep.py [--repeat 1]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "rv2fb_cell.toml"


def _client(uri: str, counts: dict, stop: threading.Event) -> None:
    """Subscribe to every channel and take what comes until ``stop``."""
    from websockets.sync.client import connect

    with connect(uri, subprotocols=["foxglove.sdk.v1"], open_timeout=30) as ws:
        channels = {}
        while not stop.is_set():
            try:
                data = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:  # (the run ended: the server went away)
                return
            if isinstance(data, str):
                msg = json.loads(data)
                if msg["op"] == "advertise":
                    new = [c for c in msg["channels"] if c["id"] not in channels]
                    channels.update({c["id"]: c for c in new})
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in new]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif data[0] == 0x01:
                counts["messages"] = counts.get("messages", 0) + 1


def _run(folder: Path, live: bool) -> tuple[dict, dict]:
    cmd = [sys.executable, "-u", "-m", "twin.cli.launch", "run", str(SCENE), "-o", str(folder)]
    cmd += ["--robot", "emulator", "--conveyor", "emulator"]
    if live:
        cmd += ["--live", "--live-port", "0"]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    counts: dict = {}
    stop = threading.Event()
    thread = None
    for line in p.stdout:
        m = re.search(r"live view of the system case: (ws://\S+)", line)
        if m and live:
            thread = threading.Thread(target=_client, args=(m.group(1), counts, stop))
            thread.start()
    p.wait()
    stop.set()
    if thread is not None:
        thread.join(10)
    summary = json.loads((folder / "summary.json").read_text())
    return summary["cases"]["system"], counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    for i in range(args.repeat):
        for live in (True, False) if i % 2 == 0 else (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                system, counts = _run(Path(tmp) / "run", live)
                lock = system["lockstep"]
                misses = sum(lock["controller_miss_periods"].values())
                print(
                    f"  {'--live, a client' if live else 'no live view    '}: "
                    f"{system['end']['how']} at {system['end']['at_s']:.1f} s, missed "
                    f"{misses} ({lock['controller_miss_periods']}), late cycles "
                    f"{lock['late_cycles']}, work median {lock['work_cpu_ms']['median']} ms "
                    f"p99 {lock['work_cpu_ms']['p99']} ms, stolen {lock['stolen_ms']} ms"
                    + (f", the client got {counts.get('messages', 0)} messages" if live else "")
                    + f" ({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )


if __name__ == "__main__":
    main()
