"""PyBullet, imported without the build-time banner its C module prints on stderr (a
user's run prints twincell's own lines only). Everything else it prints still shows."""

from __future__ import annotations

import os
import sys
from types import ModuleType

__all__ = ["pb"]


def _import_quietly() -> ModuleType:
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to silence
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _import_quietly()
