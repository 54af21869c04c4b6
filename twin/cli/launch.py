"""The ``twincell`` command's entry: where numba's cache lacks some of the compiled
core's kernels (the first run after an install, or after a change to a kernel's
source), it says so and compiles them then (about half a minute, in which nothing else
would be printed), then runs :func:`twin.cli.parser.main`.

Imports nothing of the project before that line: importing :mod:`twin.cli.parser` compiles.
"""

from __future__ import annotations

import signal

if __name__ == "__mp_main__":  # pragma: no cover (a spawned child of a run, importing it)
    # A child started by spawn (the recording, the planner) imports the run's main module
    # first, then seconds of numpy and numba: a terminal's Ctrl-C, which reaches the whole
    # process group, would land in those imports as a traceback. The run's main process
    # ends its children; they ignore the run's signals from here on.
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_sig, signal.SIG_IGN)

import hashlib
import importlib.util
import os
import pickle
import re
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["KERNEL_DIRS", "compile_stale", "main", "quiet_start", "stale_kernels"]


def quiet_start() -> None:
    """SIGINT, SIGTERM and SIGHUP, until a run puts its own flag in place
    (:mod:`twin.signals`), end the command at once with one line and 128 + the signal:
    in the seconds of imports and compiling before there is anything to keep, a
    traceback from wherever the interpreter was is all Python's own handler would give."""
    names = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)"}
    names[signal.SIGHUP] = "hung up (SIGHUP)"

    def _end(signum: int, frame: object) -> None:
        os.write(2, f"twincell: {names.get(signum, signum)} before anything ran\n".encode())
        os._exit(128 + signum)

    for sig in names:
        signal.signal(sig, _end)


_ROOT = Path(__file__).resolve().parents[2]
KERNEL_DIRS = ("control", "twin/sim", "twin/runfolder", "vision")
"""The folders whose modules define compiled kernels (``@njit``), below the project."""
_KERNEL = re.compile(rb"^@njit", re.MULTILINE)


def stale_kernels(folders: list[Path]) -> list[Path] | None:
    """The kernel modules in ``folders`` that numba will compile when they are imported:
    those with a kernel not in numba's cache beside them (``__pycache__/<module>.<kernel>-<its
    first line>.*.nbi``),
    or cached by another numba or of another source (numba's index keeps its version and
    the source file's sha256; an index that cannot be read counts as current). None when
    the caches are not beside the sources (``NUMBA_CACHE_DIR``, or a folder that cannot
    be written): unknown. (The caches :mod:`control.kernel_cache` will drop are dropped
    first by :func:`main`, so that they count as missing.)"""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        numba_version = version("numba")
    except PackageNotFoundError:
        return None
    stale = []
    for folder in folders:
        cache = folder / "__pycache__"
        if not os.access(cache if cache.is_dir() else folder, os.W_OK):
            return None
        for source in sorted(folder.glob("*.py")):
            text = source.read_bytes()
            if not _KERNEL.search(text):
                continue
            digest = hashlib.sha256(text).digest()
            # numba names an index by the kernel's first line (its decorator's): those
            # of the lines the source has now; an index of an older layout is not asked
            lines = {text.count(b"\n", 0, m.start()) + 1 for m in _KERNEL.finditer(text)}
            indexes = {}
            for f in cache.glob(f"{source.stem}.*.nbi"):
                line = re.search(r"-(\d+)\.py\d+\.nbi$", f.name)
                if line is not None and int(line.group(1)) in lines:
                    indexes.setdefault(int(line.group(1)), []).append(f)
            if set(indexes) != lines or any(
                not _current(f, numba_version, digest) for fs in indexes.values() for f in fs
            ):
                stale.append(source)
    return stale


def _current(index: Path, numba_version: str, digest: bytes) -> bool:
    """Whether numba's cache index ``index`` is of this numba and this source."""
    try:
        with index.open("rb") as f:
            made_by = pickle.load(f)
            stamp = pickle.loads(f.read())[0]
    except Exception:  # another layout of numba's index: say nothing of it
        return True
    return made_by == numba_version and stamp == digest


def _refresh_control_caches() -> None:
    """control.kernel_cache's refresh, run from its file (importing it as
    ``control.kernel_cache`` would import control, and compile)."""
    spec = importlib.util.spec_from_file_location(
        "_twincell_kernel_cache", _ROOT / "control" / "kernel_cache.py"
    )
    if spec is not None and spec.loader is not None:
        spec.loader.exec_module(importlib.util.module_from_spec(spec))


def compile_stale(stale: list[Path], root: Path) -> None:
    """Say what is to be compiled, and compile it: import the modules ``stale`` (below
    ``root``, which is on the import path), each kernel compiled as its module is."""
    if not stale:
        return
    names = ", ".join(str(p.relative_to(root)) for p in stale[:3])
    more = f" and {len(stale) - 3} more" if len(stale) > 3 else ""
    print(
        f"twincell: compiling the numeric core, once ({len(stale)} of its modules not in "
        f"numba's cache as they are now: {names}{more}; up to half a minute) ...",
        end="",
        file=sys.stderr,
        flush=True,
    )
    t0 = time.monotonic()
    for source in stale:
        importlib.import_module(".".join(source.relative_to(root).with_suffix("").parts))
    print(f" done in {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    quiet_start()
    _refresh_control_caches()
    stale = stale_kernels([_ROOT / d for d in KERNEL_DIRS])
    compile_stale(stale or [], _ROOT)
    from twin.cli import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
