"""numba's cache of a package's compiled kernels, kept true to their sources.

numba checks a cached kernel against its own source file only; a kernel compiled with
the code of a kernel from another file (``control.period`` calls ``control.core``,
which calls ``control.ik_core``) keeps the old code when only that other file changes,
after a ``git pull`` say, and nothing says so. :func:`refresh` is called before the
kernels are defined: when any of the package's kernel files differs from what the cache
was made of (a digest kept beside it), the package's cached kernels are dropped, and
compiled anew as their modules are imported.

Importing this module does it for :mod:`control` (whose ``__init__`` imports it before
anything else); another package calls :func:`refresh` the same way.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["STAMP", "kernel_files", "refresh"]

STAMP = "kernels.sha256"
"""The file in ``__pycache__`` that names the sources the cached kernels were made of."""


def _digest(files: list[Path]) -> str:
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def kernel_files(package_dir: Path) -> list[Path]:
    """The package's modules that define compiled kernels (they use ``@njit``)."""
    return [f for f in sorted(package_dir.glob("*.py")) if "@njit" in f.read_text("utf-8")]


def refresh(package_dir: Path) -> bool:
    """Drop the cached kernels of ``package_dir`` (numba's ``*.nbi``, ``*.nbc`` in its
    ``__pycache__``) unless they were made of its kernel files' sources as they are now
    (:func:`kernel_files`). Returns whether they were dropped. Nothing is done where numba caches
    elsewhere (``NUMBA_CACHE_DIR``) or the folder cannot be written (an installed
    copy: its caches are made of the sources it came with)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    cache = package_dir / "__pycache__"
    digest = _digest(kernel_files(package_dir))
    stamp = cache / STAMP
    try:
        if stamp.read_text(encoding="ascii").strip() == digest:
            return False
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for f in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
            f.unlink(missing_ok=True)
        tmp = cache / f"{STAMP}.{os.getpid()}"
        tmp.write_text(digest + "\n", encoding="ascii")
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True


refresh(Path(__file__).resolve().parent)
