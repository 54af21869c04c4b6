"""The camera worker's process: ``python -m twin.runs.camera_worker IN_FD OUT_FD``, started
by :class:`twin.runs.camera.CameraWorker` with the two pipes' ends it reads and writes."""

from __future__ import annotations

import sys
from multiprocessing.connection import Connection

from twin.runs.camera import serve


def main(argv: list[str]) -> int:
    requests = Connection(int(argv[0]), writable=False)
    answers = Connection(int(argv[1]), readable=False)
    serve(requests, answers)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
