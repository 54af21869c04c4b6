"""The machine's own stalls, witnessed: when did it not run even a top-priority thread?

``build/firmware/stall_witness`` (C, ``make stall-witness``) keeps one thread on each CPU
under SCHED_FIFO 99, above every thread of ours, waking every millisecond on the
monotonic clock; a wake later than :attr:`StallWitness.threshold_s` (0.3 ms) is a
stall, written to a file as it ends (see its source). Nothing of ours at a lower
priority can hold such a thread off: a stall is a hypervisor that took the virtual CPU
away (seen here as up to tens of milliseconds, with or without the steal /proc/stat
counts) or a non-preemptible stretch of the kernel. So a lockstep cycle that missed its
period while the witness stalled for half a period or more of it was the machine's,
whatever its CPU time says (a virtual CPU taken away mid-work counts as the thread's
CPU time on this kind of host).

The witness costs a wake a millisecond on each CPU (a few microseconds each). Where it
is not built, or the OS refuses it SCHED_FIFO, :meth:`StallWitness.start` says so in
one warning and the witness reports nothing (:attr:`StallWitness.watching` False).
"""

from __future__ import annotations

import logging
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["WITNESS", "Stall", "StallWitness"]

WITNESS = Path(__file__).resolve().parents[1] / "build" / "firmware" / "stall_witness"
"""The witness's program (``make stall-witness``)."""
_SOURCE = Path(__file__).resolve().parent / "stall_witness" / "stall_witness.c"
_READY_S = 2.0  # how long its start may take

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Stall:
    """One stretch the witness's thread on ``cpu`` should have run and did not [s, on the
    monotonic clock]."""

    cpu: int
    start: float
    end: float

    @property
    def length_s(self) -> float:
        return self.end - self.start


class StallWitness:
    """The witness as a child process (a context manager); its stalls read as they come.

    Args:
        threshold_s: A wake later than this is a stall [s].
        priority: Its SCHED_FIFO priority (above the loop's and the emulators').
    """

    def __init__(self, threshold_s: float = 3e-4, priority: int = 99) -> None:
        if not 1e-4 <= threshold_s <= 1.0:
            raise ValueError(f"threshold_s must be within 0.1 ms and 1 s, not {threshold_s!r}")
        self.threshold_s = threshold_s
        self.priority = priority
        self.watching = False
        self.cpus = 0
        self.watched_to: float | None = None
        self._stalls: list[Stall] = []
        self._proc: subprocess.Popen | None = None
        self._dir: tempfile.TemporaryDirectory | None = None
        self._file = None
        self._rest = ""

    def __enter__(self) -> StallWitness:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> StallWitness:
        """Starts the witness and waits until each CPU has its thread (at most 2 s)."""
        if not WITNESS.exists() or WITNESS.stat().st_mtime < _SOURCE.stat().st_mtime:
            r = subprocess.run(
                ["make", "-s", "-C", str(WITNESS.parents[2]), "stall-witness"],
                capture_output=True,
                text=True,
            )
            if r.returncode != 0:
                log.warning("the stall witness is not built (%s): no stalls", r.stderr.strip())
                return self
        self._dir = tempfile.TemporaryDirectory(prefix="twincell-stalls-")
        path = Path(self._dir.name) / "stalls.txt"
        path.touch()
        self._file = path.open()
        cmd = [str(WITNESS), str(path), "--threshold-us", str(round(self.threshold_s * 1e6))]
        cmd += ["--priority", str(self.priority)]
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline = time.monotonic() + _READY_S
        while self.cpus == 0 and time.monotonic() < deadline and self._proc.poll() is None:
            time.sleep(0.005)
            self._read()
        if self.cpus == 0:
            log.warning("the stall witness did not start: no stalls")
            self.close()
        elif not self.watching:
            log.warning("the OS refused the stall witness SCHED_FIFO: no stalls")
        return self

    def stalls(self) -> list[Stall]:
        """Every stall so far (read from its file now)."""
        self._read()
        return list(self._stalls)

    def stalled_s(self, start: float, end: float) -> float:
        """The longest any one CPU stalled within ``start``..``end`` [s] (0 where the
        witness is not watching)."""
        self._read()
        if not self.watching:
            return 0.0
        per_cpu: dict[int, float] = {}
        for s in reversed(self._stalls):
            if s.end < start - 1.0:  # (they come in order of their ends, give or take)
                break
            overlap = min(s.end, end) - max(s.start, start)
            if overlap > 0:
                per_cpu[s.cpu] = per_cpu.get(s.cpu, 0.0) + overlap
        return max(per_cpu.values(), default=0.0)

    def summary(self) -> dict[str, object]:
        """For a run's summary: whether it watched, its stalls' count, longest and total
        (per CPU, summed) [ms]."""
        self._read()
        lengths = [s.length_s for s in self._stalls]
        return {
            "watching": self.watching,
            "stalls": len(lengths),
            "longest_ms": round(max(lengths, default=0.0) * 1e3, 3),
            "total_ms": round(sum(lengths) * 1e3, 1),
        }

    def close(self) -> None:
        """Ends the witness (its stalls so far stay readable)."""
        if self._proc is not None:
            self._read()
            if self._proc.poll() is None:
                self._proc.terminate()
                try:
                    self._proc.wait(1.0)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
            for pipe in (self._proc.stdin, self._proc.stderr):
                if pipe is not None:
                    pipe.close()
            self._proc = None
        if self._file is not None:
            self._read()
            self._file.close()
            self._file = None
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None

    def _read(self) -> None:
        if self._file is None:
            return
        text = self._rest + self._file.read()
        lines = text.split("\n")
        self._rest = lines.pop()  # a line not yet ended
        for line in lines:
            f = line.split()
            if not f:
                continue
            if f[0] == "S" and len(f) == 4:
                self._stalls.append(Stall(int(f[1]), float(f[2]), float(f[3])))
            elif f[0] == "A" and len(f) == 2:
                self.watched_to = float(f[1])
            elif f[0] == "R" and len(f) == 3:
                self.cpus = int(f[1])
                self.watching = int(f[2]) > 0
