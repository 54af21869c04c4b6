"""The camera worker's process: ``python -m twin.camera.process IN_FD OUT_FD``, started
by :class:`twin.camera.worker.CameraWorker` with the two pipes' ends it reads and writes.

It runs in a session of its own (the terminal's Ctrl-C and hang-up reach the run's main
process, which ends it by closing its pipe), and the run's signals are ignored here; a
run whose main process is gone (its pipe broken) ends this one quietly."""

from __future__ import annotations

import signal
import sys

for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # (before the imports below)
    signal.signal(_sig, signal.SIG_IGN)

from multiprocessing.connection import Connection  # noqa: E402

from twin.camera.worker import serve  # noqa: E402


def main(argv: list[str]) -> int:
    requests = Connection(int(argv[0]), writable=False)
    answers = Connection(int(argv[1]), readable=False)
    try:
        serve(requests, answers)
    except (BrokenPipeError, EOFError, ConnectionResetError):
        return 0  # the run's end of the pipes is gone: nothing to answer
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
